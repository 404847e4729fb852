# Four inertias coupled by three clutches: the Modelica Standard Library's
# Rotational.Examples.CoupledClutches, written as a torsional network.
#
# Source: Modelica Standard Library 4.0, Modelica.Mechanics.Rotational.Examples.
# CoupledClutches (its documentation: three friction elements, 27 mode
# combinations). J1..J4 = 1 kg m^2 in a chain J1 -clutch1- J2 -clutch2- J3
# -clutch3- J4; J1 starts at 10 rad/s, the others at rest; a torque
# 10 sin(2 pi 5 t) N m drives J1 (reacting on the fixed frame). Each clutch:
# cgeo = 1, fn_max = 20 N, kinetic friction coefficient 0.5, peak 1.1 (static /
# kinetic); normalised normal forces sin(2 pi 0.2 t + pi/2) for clutch1, a step
# 0 -> 1 at 0.4 s for clutch2 and at 0.9 s for clutch3. A clutch is free while
# its normal force is zero or negative (clutch1 after t = 1.25 s).
#
# pwsys writes the equations: the states are each clutch's relative angle and
# speed (clutchk_phi_rel = phi_a - phi_b, clutchk_w_rel = w_a - w_b, a -> b along
# the chain) and the speed J4_w of the last inertia; the outputs J1_w..J3_w are
# the other absolute speeds. clutchk_tau is the torque clutch k passes from its
# first inertia to its second (positive accelerates the second); Modelica's
# clutch.tau, the cut torque at flange_b with w_rel = w_b - w_a, is its negative.
# Simulate 0 <= t <= 1.5 s (the example's stop time).

model: coupled_clutches
description: >
  Modelica's CoupledClutches: four inertias in a chain with three clutches, a
  harmonic drive torque on the first, time-varying and stepped normal forces.
source: Modelica Standard Library, Rotational.Examples.CoupledClutches

parameters:
  J:      {value: 1,   unit: kg m^2, positive: true, description: each inertia}
  w0:     {value: 10,  unit: rad/s, description: initial speed of J1}
  T1:     {value: 10,  unit: N m, description: amplitude of the drive torque on J1}
  f1:     {value: 5,   unit: Hz, positive: true, description: frequency of the drive torque}
  fn_max: {value: 20,  unit: N, positive: true, description: maximum normal force}
  mu:     {value: 0.5, min: 0, description: kinetic friction coefficient}
  peak:   {value: 1.1, min: 1, description: static over kinetic friction}
  cgeo:   {value: 1,   unit: m, positive: true, description: geometry constant (torque per normal force)}
  f2:     {value: 0.2, unit: Hz, positive: true, description: frequency of clutch1's normal force}

inputs:
  drive: {value: T1*sin(2*pi*f1*t), unit: N m, description: drive torque on J1}
  fn1:   {value: sin(2*pi*f2*t + pi/2), description: normalised normal force of clutch1}

elements:
  step2: {type: schedule, times: [0.4], values: [0, 1]}   # clutch2's normalised normal force
  step3: {type: schedule, times: [0.9], values: [0, 1]}   # clutch3's

network:
  inertias:
    J1: {inertia: J, speed: w0}
    J2: J
    J3: J
    J4: J
  torques: {J1: drive}
  clutches:
    clutch1: {between: [J1, J2], normal: fn_max*fn1, mu: mu, peak: peak, cgeo: cgeo}
    clutch2: {between: [J2, J3], normal: fn_max*step2, mu: mu, peak: peak, cgeo: cgeo}
    clutch3: {between: [J3, J4], normal: fn_max*step3, mu: mu, peak: peak, cgeo: cgeo}
