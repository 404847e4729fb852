# expect: clutch c1: 'J3' is not an inertia (inertias: J1, J2; or 'ground')
# line: 15
# kind: a network element between unknown inertias
model: chain
description: two inertias and a clutch
parameters:
  J:  {value: 1.0, positive: true}
  T0: {value: 5, min: 0}
inputs:
  drive: 10*sin(2*pi*5*t)
network:
  inertias: {J1: {inertia: J, speed: 10}, J2: J}
  torques: {J1: drive}
  clutches:
    c1: {between: [J1, J3], kinetic: T0}
