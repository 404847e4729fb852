# expect: clutch friction: slip 'vv' is not a state
# line: 27
# kind: a composed element between coordinates that are not states
model: block
description: mass on a spring with a Coulomb friction element (modes composed)
parameters:
  m:  {value: 1.0, positive: true}
  k:  {value: 100, positive: true}
  c:  {value: 0.5, min: 0}
  Fs: {value: 2, min: 0}
  F:  5
  w:  {value: 10, positive: true}
states:
  x: {unit: m}
  v: {unit: m/s}
inputs:
  u: F*sin(w*t)
flow:
  x: v
  v: (u - k*x - c*v - Ff)/m
initial:
  state: {x: 0, v: 0}
elements:
  friction:
    type: clutch
    torque: Ff
    slip: vv
    kinetic: Fs
