# The Duan & Singh driveline of models/driveline.yaml written with a clutch
# element instead of hand-written modes: the same flow, no Gamma, no Table 2;
# pwsys derives the stick torque and the transition logic.

model: driveline_elements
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

states:
  delta1:     {unit: rad, cyclic: true, description: relative angle across the clutch}
  delta1_dot: {unit: rad/s, description: slip speed of the clutch}
  delta2:     {unit: rad, description: relative angle across the spring K}
  delta2_dot: {unit: rad/s}

inputs:
  Te: {value: Tm + Tp*sin(2*pi*f*t), unit: N m, description: engine torque}
  TD: {value: Tm, unit: N m, description: drag load}
  # Total angular momentum, from d/dt (I1 w1 + I2 w2 + I3 w3) = Te - TD = Tp sin(2 pi f t)
  # with the system at rest at t = 0: it restores the absolute speeds for the energy outputs.
  Lmom: {value: Tp*(1 - cos(2*pi*f*t))/(2*pi*f), unit: N m s}

definitions:
  alpha: I2/I1
  beta: I2/I3
  # Torque the clutch must carry to stay stuck (eq 29): the test function Gamma
  # and the decision function Re of Table 2 (numerically identical).
  # Absolute speeds (eqs 1-3): L = (I1 + I2 + I3) w3 + (I1 + I2) delta2_dot + I1 delta1_dot.
  w3: (Lmom - (I1 + I2)*delta2_dot - I1*delta1_dot)/(I1 + I2 + I3)
  w2: w3 + delta2_dot
  w1: w2 + delta1_dot

# Eqs (4)-(5) with the friction torque Tf of each mode (divided by I2).
flow:
  delta1: delta1_dot
  delta1_dot: (alpha*Te - C*alpha*(delta1_dot + delta2_dot) + K*delta2 - (1 + alpha)*Tf)/I2
  delta2: delta2_dot
  delta2_dot: (beta*TD - C*beta*(delta1_dot + delta2_dot) - (1 + beta)*K*delta2 + Tf)/I2

outputs:
  Tf: {value: Tf, unit: N m}          # friction torque: Gamma while sticking, +-Tsf while slipping
  Te: {value: Te, unit: N m}
  # Energy bookkeeping: d(energy)/dt = power_in - power_loss (an invariant the tests check).
  energy: {value: I1*w1**2/2 + I2*w2**2/2 + I3*w3**2/2 + K*delta2**2/2, unit: J}
  power_in: {value: Te*w1 - TD*w3, unit: W}
  power_loss: {value: C*(w1 - w3)**2 + Tf*delta1_dot, unit: W}

initial:
  time: 0
  state: {delta1: 0, delta1_dot: 0, delta2: Tm/K, delta2_dot: 0}

elements:
  clutch:
    type: clutch
    slip: delta1_dot
    torque: Tf
    kinetic: Tsf
