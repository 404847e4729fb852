# expect: impact stop: an impact needs a stop
# line: 15
# kind: an impact element without a stop position
model: bouncer
description: impact oscillator written with an impact element, its stop forgotten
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
    restitution: 0.8
    torque: Fs
