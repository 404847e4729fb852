# expect: clutch friction: the kinetic friction torque is negative (-2
# line: 28
# kind: a clutch with negative friction
model: block
description: mass on a spring with a Coulomb friction element (modes composed)
parameters:
  m:  {value: 1.0, positive: true}
  k:  {value: 100, positive: true}
  c:  {value: 0.5, min: 0}
  Fs: -2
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
    slip: v
    kinetic: Fs
