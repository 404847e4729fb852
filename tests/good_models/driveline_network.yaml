# The Duan & Singh driveline of models/driveline.yaml as a torsional network:
# inertias, the clutch, the spring K and the fluid-path damper C, connected by
# name; pwsys writes the equations, the stick torque and the transition logic.

model: driveline_network
description: >
  Duan & Singh (2006) 3dof torsional driveline with a torque-converter clutch:
  stick, positive slip and negative slip of a Coulomb friction path (Table 1, Table 2).

parameters:
  I1:  {value: 0.20, unit: kg m^2, positive: true, description: flywheel + front cover + impeller inertia}
  I2:  {value: 0.02, unit: kg m^2, positive: true, description: friction shoe assembly (secondary) inertia}
  I3:  {value: 6.6,  unit: kg m^2, positive: true, description: reflected inertia of the rest of the driveline}
  C:   {value: 1.0,  unit: N m s/rad, min: 0, description: viscous damping of the fluid path}
  K:   {value: 1010, unit: N m/rad, positive: true, description: torsional stiffness}
  Tsf: {value: 350,  unit: N m, min: 0, description: saturation (kinetic = static) friction torque}
  Tm:  {value: 100,  unit: N m, description: mean engine torque (= drag load TD)}
  Tp:  {value: 250,  unit: N m, description: amplitude of the pulsating engine torque}
  f:   {value: 7,    unit: Hz, positive: true, description: excitation frequency}

inputs:
  Te: {value: Tm + Tp*sin(2*pi*f*t), unit: N m, description: engine torque}
  TD: {value: Tm, unit: N m, description: drag load}

network:
  inertias: {J1: I1, J2: I2, J3: I3}
  torques: {J1: Te, J3: -TD}
  clutches:
    tcc: {between: [J1, J2], kinetic: Tsf}
  springs:
    K: {between: [J2, J3], stiffness: K}
  dampers:
    C: {between: [J1, J3], damping: C}

initial:
  state: {K_phi_rel: Tm/K}
