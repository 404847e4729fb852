# expect: impact stop: the restitution is 1.5 for the default parameters
# line: 22
# kind: an impact stop with a restitution above 1
model: bouncer
description: impact oscillator written with an impact element
parameters:
  e: 1.5
  d: {value: 1.0, positive: true}
states:
  x: {unit: m}
  v: {unit: m/s}
inputs:
  F: 0.5*cos(0.8*t)
flow:
  x: v
  v: F - 0.1*v - x - Fs
elements:
  stop:
    type: impact
    angle: x
    speed: v
    restitution: e
    torque: Fs
    upper: d
