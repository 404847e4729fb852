# The Duan & Singh driveline as a torsional network: the same system as
# models/driveline.yaml, in a dozen lines of connections instead of equations.
#
# Source: Duan & Singh, J. Sound Vib. 289 (2006) 657-688, eqs (1)-(3) (the
# network) and Table 1 (parameters): I1 driven by Te, the torque-converter
# clutch (Coulomb friction, mu_s = mu_k) between I1 and I2, the stiffness K
# between I2 and I3, the fluid path C between I1 and I3, the drag TD on I3.
# pwsys writes the equations (tree coordinates: tcc_phi_rel, tcc_w_rel across
# the clutch, K_phi_rel, K_w_rel across the spring, and the speed J3_w of the
# last inertia, the rigid-body motion, cyclic), derives the stick torque
# (tcc_tau while stuck equals Gamma, eq 29, symbolically) and the transitions
# of Table 2. Its runs equal models/driveline.yaml's to 1e-12 s in event time
# (tests/test_composition.py); tcc_tau is Tf, K_phi_rel is delta2.

model: driveline_network
description: >
  Duan & Singh (2006) driveline written as a torsional network (inertias, clutch,
  spring, damper, torques); equations, stick torque and transitions generated.
source: Duan & Singh (2006), eqs (1)-(3), Table 1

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
