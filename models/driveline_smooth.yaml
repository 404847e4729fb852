# The driveline of driveline.yaml with SMOOTHED friction (one non-linear mode).
#
# Source: Duan & Singh, J. Sound Vib. 289 (2006) 657-688:
#   smoothed friction    eq (14): Tf = Tsf tanh(sigma delta1_dot)
#   equations            eqs (15)-(16) (= eqs 4-5 with that Tf)
#   integrator           the paper: explicit Runge-Kutta 5(4), Dormand-Prince (Section 5.1),
#                        RK45 (`--method RK45`); here LSODA, which switches to a stiff
#                        method where sigma makes the flow stiff (100x faster at sigma = 100)
#   parameters           Table 1, plus the conditioning factor sigma (Figs 2e, 6, 7)
# Parameter and output names are those of driveline.yaml, so sweeps and
# comparisons line up. sigma = 100 s/rad reproduces the discontinuous model
# closely; sigma = 0.5 shows no pure stick; a very large sigma makes the
# equations stiff for an explicit method (Section 5.6).

model: driveline_smooth
description: >
  Duan & Singh (2006) 3dof driveline with the smoothed friction Tf = Tsf tanh(sigma delta1_dot)
  (eqs 14-16), integrated with solve_ivp.

parameters:
  I1:  {value: 0.20, unit: kg m^2, positive: true, description: flywheel + front cover + impeller inertia}
  I2:  {value: 0.02, unit: kg m^2, positive: true, description: friction shoe assembly (secondary) inertia}
  I3:  {value: 6.6,  unit: kg m^2, positive: true, description: reflected inertia of the rest of the driveline}
  C:   {value: 1.0,  unit: N m s/rad, min: 0, description: viscous damping of the fluid path}
  K:   {value: 1010, unit: N m/rad, positive: true, description: torsional stiffness}
  Tsf: {value: 350,  unit: N m, min: 0, description: saturation friction torque}
  Tm:  {value: 100,  unit: N m, description: mean engine torque (= drag load TD)}
  Tp:  {value: 250,  unit: N m, description: amplitude of the pulsating engine torque}
  f:   {value: 7,    unit: Hz, positive: true, description: excitation frequency}
  sigma: {value: 100, unit: s/rad, positive: true, description: conditioning factor of eq 14}

states:
  delta1:     {unit: rad, cyclic: true, description: relative angle across the clutch}
  delta1_dot: {unit: rad/s, description: slip speed of the clutch}
  delta2:     {unit: rad, description: relative angle across the spring K}
  delta2_dot: {unit: rad/s}

inputs:
  Te: {value: Tm + Tp*sin(2*pi*f*t), unit: N m, description: engine torque}
  TD: {value: Tm, unit: N m, description: drag load}

definitions:
  alpha: I2/I1
  beta: I2/I3
  Tf: Tsf*tanh(sigma*delta1_dot)
  Gamma: I2/(I1 + I2)*Te - I2/(I1 + I2)*C*delta2_dot + I1/(I1 + I2)*K*delta2

solver: {method: LSODA, rtol: 1.0e-8, atol: 1.0e-10}

initial:
  mode: smooth
  time: 0
  state: {delta1: 0, delta1_dot: 0, delta2: Tm/K, delta2_dot: 0}

outputs:
  Tf: {value: Tf, unit: N m}
  Te: {value: Te, unit: N m}
  Gamma: {value: Gamma, unit: N m}

modes:
  smooth:
    description: one non-linear mode, eqs (15)-(16)
    nonlinear: true
    flow:
      delta1: delta1_dot
      delta1_dot: (alpha*Te - C*alpha*(delta1_dot + delta2_dot) + K*delta2 - (1 + alpha)*Tf)/I2
      delta2: delta2_dot
      delta2_dot: (beta*TD - C*beta*(delta1_dot + delta2_dot) - (1 + beta)*K*delta2 + Tf)/I2
