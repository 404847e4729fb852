# Bi-linear (massless-link) torsional friction system of Fig. 8: the driveline
# of models/driveline.yaml with the secondary inertia removed (I2 -> 0), so the
# spring K is connected to the dry-friction clutch through a massless link.
#
# Source: Duan & Singh, "Dynamics of a 3dof torsional system with a dry friction
# controlled path", J. Sound Vib. 289 (2006) 657-688, Section 6.1.
#   relative coordinates   delta1 = theta1 - theta2 (across the clutch)
#                          delta2 = theta2 - theta3 (across the spring K)
#   positive slip          eq (32): I1e d1'' + C d1' + Tsf = (I3 Te + I1 TD)/(I1 + I3),
#                          delta2 = Tsf/K, delta2_dot = 0
#   negative slip          eq (33): the same with -Tsf, delta2 = -Tsf/K, delta2_dot = 0
#   pure stick             eq (34): I1e d2'' + C d2' + K d2 = Tm + I3/(I1 + I3) Tp(t),
#                          delta1 fixed, delta1_dot = 0
#   test/decision function eq (35): Gamma = Re = K delta2
#   stick -> slip jump     eq (40): theta1' - theta3' = delta1_dot + delta2_dot is
#                          continuous, so delta1_dot(0+) = delta2_dot(0-), delta2_dot(0+) = 0
#   with I1e = I1 I3/(I1 + I3); Te = Tm + Tp sin(2 pi f t) and TD = Tm (Sec. 3.2),
#   parameters from Table 1 (I2 dropped).
#
# Derivation of eq (32) from eqs (1)-(3) with I2 = 0 (checked, it agrees with the
# paper): eq (2) becomes K delta2 = Tf, i.e. the massless link carries the
# friction torque to the spring. In slip Tf = +-Tsf, hence delta2 = +-Tsf/K and
# delta2_dot = 0, so delta1_dot = theta1' - theta3'. Subtracting eq (3)/I3 from
# eq (1)/I1 gives (theta1 - theta3)'' = Te/I1 + TD/I3 - C (1/I1 + 1/I3) u
# - Tf (1/I1 + 1/I3) with u = theta1' - theta3'; multiplying by I1e gives eq (32)
# (and, with TD = Tm, eq (36)). In stick delta1_dot = 0, u = delta2_dot and
# Tf = K delta2, which gives eq (34) the same way.
#
# Two misprints of the paper, for anyone comparing with its closed form:
# eq (41) reads exp(-(C/I1) t) but eq (38) (and the derivation) give
# exp(-(C/I1e) t); eq (37b) should read phi_c = [t_c - P int(t_c/P)] omega.
#
# Event logic as in the driveline (Table 2). Stick -> slip when |Re| = |K delta2|
# reaches Tsf. Slip -> stick when delta1_dot reaches zero; the condition on Re
# chooses stick or reverse slip. In this model Re = K delta2 = +-Tsf for the whole
# slip phase, so at the end of a positive slip Re = Tsf >= -Tsf and the condition
# always chooses stick: reverse slip straight from slip cannot occur without a
# secondary inertia (delta2 must first travel from Tsf/K to -Tsf/K in stick).
# The reverse-slip branches are kept for the structure of Table 2; they are
# never taken.
#
# delta1 is cyclic: no spring acts across the clutch, so it never enters the
# equations (it drifts under the mean load) and periodicity checks ignore it.
#
# Energy outputs: with I2 = 0 the total angular momentum is L = I1 w1 + I3 w3,
# L' = Te - TD = Tp sin(2 pi f t); from rest at t = 0, L = Tp (1 - cos)/(2 pi f).
# With u = w1 - w3 = delta1_dot + delta2_dot (continuous at every event),
# w3 = (L - I1 u)/(I1 + I3) and w1 = w3 + u. d(energy)/dt = power_in - power_loss.

model: bilinear
description: >
  Duan & Singh (2006) Fig. 8 bi-linear torsional friction system (massless link
  between the spring K and the Coulomb clutch): stick (eq 34), positive and
  negative slip (eqs 32-33), decision function Re = K delta2 (eq 35), velocity
  jump of eq 40 at stick -> slip.
source: Duan & Singh, J. Sound Vib. 289 (2006) 657-688, Section 6.1, eqs (32)-(35), (40)

parameters:
  I1:  {value: 0.20, unit: kg m^2, positive: true, description: flywheel + front cover + impeller inertia}
  I3:  {value: 6.6,  unit: kg m^2, positive: true, description: reflected inertia of the rest of the driveline}
  C:   {value: 1.0,  unit: N m s/rad, min: 0, description: viscous damping of the fluid path}
  K:   {value: 1010, unit: N m/rad, positive: true, description: torsional stiffness}
  Tsf: {value: 350,  unit: N m, positive: true, description: saturation (kinetic = static) friction torque}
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
  Lmom: {value: Tp*(1 - cos(2*pi*f*t))/(2*pi*f), unit: N m s, description: total angular momentum}

definitions:
  I1e: I1*I3/(I1 + I3)
  # Right-hand side of eqs (32)-(34): I3/(I1 + I3) Te + I1/(I1 + I3) TD.
  Teff: (I3*Te + I1*TD)/(I1 + I3)
  Re: K*delta2                     # eq (35): test function Gamma = decision function Re
  u: delta1_dot + delta2_dot       # theta1' - theta3'
  w3: (Lmom - I1*u)/(I1 + I3)
  w1: w3 + u

flow:
  delta1: delta1_dot

outputs:
  Tf: {value: Tf, unit: N m}          # friction torque: K delta2 while sticking, +-Tsf while slipping
  Te: {value: Te, unit: N m}
  Re: {value: Re, unit: N m}
  Gamma: {value: Re, unit: N m}
  energy: {value: I1*w1**2/2 + I3*w3**2/2 + K*delta2**2/2, unit: J}
  power_in: {value: Te*w1 - TD*w3, unit: W}
  power_loss: {value: C*u**2 + Tf*delta1_dot, unit: W}

initial:
  mode: stick
  time: 0
  state: {delta1: 0, delta1_dot: 0, delta2: Tm/K, delta2_dot: 0}

modes:
  stick:
    description: clutch locked (eq 34); the link carries Tf = K delta2.
    definitions:
      Tf: K*delta2
    flow:
      delta1: 0
      delta1_dot: 0
      delta2: delta2_dot
      delta2_dot: (Teff - C*delta2_dot - K*delta2)/I1e
    transitions:
      # |Re| reaches Tsf. Eq (40): delta1_dot takes the spring's rate, the
      # spring stops at exactly +-Tsf/K.
      - to: slip_pos
        guard: Re - Tsf
        direction: rising
        reset: {delta1_dot: delta2_dot, delta2_dot: 0, delta2: Tsf/K}
      - to: slip_neg
        guard: Re + Tsf
        direction: falling
        reset: {delta1_dot: delta2_dot, delta2_dot: 0, delta2: -Tsf/K}

  slip_pos:
    description: positive slip, delta1_dot > 0, Tf = +Tsf (eq 32); the spring holds Tsf/K.
    definitions:
      Tf: Tsf
    flow:
      delta1_dot: (Teff - C*delta1_dot - Tsf)/I1e
      delta2: 0
      delta2_dot: 0
    transitions:
      - to: stick
        guard: delta1_dot
        direction: falling
        condition: Re >= -Tsf
        reset: {delta1_dot: 0}
        priority: 1
      - to: slip_neg          # never taken: Re = Tsf here (see the header)
        guard: delta1_dot
        direction: falling
        condition: Re < -Tsf
        reset: {delta1_dot: 0, delta2: -Tsf/K}
        priority: 2

  slip_neg:
    description: negative slip, delta1_dot < 0, Tf = -Tsf (eq 33); the spring holds -Tsf/K.
    definitions:
      Tf: -Tsf
    flow:
      delta1_dot: (Teff - C*delta1_dot + Tsf)/I1e
      delta2: 0
      delta2_dot: 0
    transitions:
      - to: stick
        guard: delta1_dot
        direction: rising
        condition: Re <= Tsf
        reset: {delta1_dot: 0}
        priority: 1
      - to: slip_pos          # never taken: Re = -Tsf here (see the header)
        guard: delta1_dot
        direction: rising
        condition: Re > Tsf
        reset: {delta1_dot: 0, delta2: Tsf/K}
        priority: 2
