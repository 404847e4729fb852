# expect: target mode slip_pos is non-linear
# line: 39
# kind: a linear mode (the initial one) switches into a non-linear mode (solve_ivp), which the exact engine cannot hand a run to
model: block
description: mass on a spring with Coulomb friction (stick, positive and negative slip)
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
  s: {cyclic: true, description: distance slid}
inputs:
  u: F*sin(w*t)
definitions:
  Fnet: u - k*x
flow:
  x: v
  v: (u - k*x - c*v - Ff)/m
  s: v
outputs:
  Ff: Ff
initial:
  mode: stick
  time: 0
  state: {x: 0, v: 0, s: 0}
modes:
  stick:
    definitions:
      Ff: Fnet
    flow:
      x: 0
      v: 0
    transitions:
      - {to: slip_pos, guard: Fnet - Fs, direction: rising}
      - {to: slip_neg, guard: Fnet + Fs, direction: falling}
  slip_pos:
    nonlinear: true
    definitions:
      Ff: Fs*tanh(100*v)
  slip_neg:
    definitions:
      Ff: -Fs
    transitions:
      - {to: stick, guard: v, direction: rising, reset: {v: 0}}
