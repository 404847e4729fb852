# A linear oscillator driven at two harmonics, w and 301 w, with two identical
# modes that switch where x crosses zero. The modes change nothing, so the
# steady state is the linear closed form; the fast harmonic makes x cross zero
# about 600 times per forcing period, more than one kernel call records.
model: two_tone
description: linear oscillator at two forcing harmonics, switching modes at every zero of x
parameters:
  m:  {value: 1.0, positive: true}
  k:  {value: 100, positive: true}
  c:  {value: 1.0, min: 0}
  F1: 1.0
  F2: 3000.0
  w:  {value: 1.0, positive: true}
states:
  x: {unit: m}
  v: {unit: m/s}
inputs:
  u: F1*cos(w*t) + F2*cos(301*w*t)
flow:
  x: v
  v: (u - k*x - c*v)/m
initial:
  mode: up
  time: 0
  state: {x: 0.001, v: 0}
modes:
  up:
    transitions:
      - {to: down, guard: x, direction: falling}
  down:
    transitions:
      - {to: up, guard: x, direction: rising}
