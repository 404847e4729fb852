# expect: the network is not connected: {J1, J2}; {J3}
# line: 12
# kind: a network with an inertia nothing connects
model: chain
description: three inertias, one of them loose
parameters:
  J:  {value: 1.0, positive: true}
  T0: {value: 5, min: 0}
inputs:
  drive: 10*sin(2*pi*5*t)
network:
  inertias: {J1: {inertia: J, speed: 10}, J2: J, J3: J}
  torques: {J1: drive}
  clutches:
    c1: {between: [J1, J2], kinetic: T0}
