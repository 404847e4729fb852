# expect: clutch c1: the kinetic friction torque is negative (-5
# line: 15
# kind: a network clutch with negative friction
model: chain
description: two inertias and a clutch
parameters:
  J:  {value: 1.0, positive: true}
  T0: -5
inputs:
  drive: 10*sin(2*pi*5*t)
network:
  inertias: {J1: {inertia: J, speed: 10}, J2: J}
  torques: {J1: drive}
  clutches:
    c1: {between: [J1, J2], kinetic: T0}
