# Gear pair with backlash: a 1dof oscillator whose spring has a dead zone of
# half-width b (a clearance), driven by a mean load and a harmonic load.
#
# Source: none of the papers here gives this model; it is the standard
# single-degree-of-freedom gear-pair (backlash) oscillator, written for pwsys
# directly from Newton's law:
#     m x'' + c x' + k dz(x) = F0 + F1 cos(omega t)
#     dz(x) = x - b   (x >= b,   contact on the drive flank:  mode contact_pos)
#           = 0       (|x| < b,  free flight in the backlash: mode free)
#           = x + b   (x <= -b,  contact on the back flank:  mode contact_neg)
#   x      dynamic transmission error (relative displacement along the line of
#          action), m
#   m      equivalent mass of the pair, kg
#   c      mesh damping, N s/m (acts in every mode, as in the usual model)
#   k      mesh stiffness, N/m
#   b      half the backlash, m
#   F0     mean transmitted load, N;  F1 amplitude of the load fluctuation, N
#   omega  excitation frequency, rad/s (omega = 2 pi f)
# The defaults are chosen here (there is no paper value): unit mass, stiffness
# and half-backlash (natural frequency 1 rad/s in contact), damping ratio
# c/(2 sqrt(k m)) = 0.025, F0 = 0.1, F1 = 0.2 and omega = 0.6: a case whose
# periodic steady state (stable, period one) crosses the backlash both ways
# every cycle (double-sided impacts: contact_pos -> free -> contact_neg ->
# free). With F1 = 0.05 contact is lost for 0.708 < omega < 1.223 (single-sided);
# for some cases in between (e.g. F1 = 0.2, omega = 0.9-1.3) `pwsys steady`
# finds no periodic orbit (period <= 8, within 400 periods).
# Whenever the linear amplitude F1/sqrt((k - m omega^2)^2 + (c omega)^2) stays
# below F0/k the pair never leaves the drive flank and the response is that
# of the linear oscillator about x = b + F0/k.
#
# The spring is continuous at x = +-b, so the state is continuous at every
# contact change and no reset is needed; an "impact" is the re-engagement of
# the mesh spring with a non-zero approach speed.
#
# Energy outputs: energy = kinetic + mesh-spring potential (mode by mode);
# d(energy)/dt = power_in - power_loss exactly.
#
# Initial state: static equilibrium on the drive flank under the mean load,
# x = b + F0/k (meant for F0 > 0; for F0 < 0 that state lies outside
# contact_pos and the initial-state rule moves it to free at t = 0).

model: clearance
description: >
  1dof gear pair with backlash: mass-spring-damper whose spring has a dead zone
  of +-b (contact on either flank or free flight), mean plus harmonic load.
source: not from a paper here; the standard 1dof backlash (dead-zone) oscillator

parameters:
  m:     {value: 1.0,  unit: kg, positive: true, description: equivalent mass}
  c:     {value: 0.05, unit: N s/m, min: 0, description: mesh damping}
  k:     {value: 1.0,  unit: N/m, positive: true, description: mesh stiffness}
  b:     {value: 1.0,  unit: m, positive: true, description: half backlash}
  F0:    {value: 0.1,  unit: N, description: mean load}
  F1:    {value: 0.2,  unit: N, min: 0, description: amplitude of the harmonic load}
  omega: {value: 0.6,  unit: rad/s, positive: true, description: excitation frequency}

states:
  x: {unit: m, description: relative displacement (transmission error)}
  v: {unit: m/s, description: relative velocity}

inputs:
  F: {value: F0 + F1*cos(omega*t), unit: N, description: mean plus harmonic load}

flow:
  x: v
  v: (F - c*v - Fk)/m

outputs:
  Fk: {value: Fk, unit: N}                     # mesh spring force k dz(x)
  F: {value: F, unit: N}
  energy: {value: m*v**2/2 + Ep, unit: J}
  power_in: {value: F*v, unit: W}
  power_loss: {value: c*v**2, unit: W}

initial:
  mode: contact_pos
  time: 0
  state: {x: b + F0/k, v: 0}

modes:
  contact_pos:
    description: drive-flank contact, x >= b, spring force k (x - b)
    definitions:
      Fk: k*(x - b)
      Ep: k*(x - b)**2/2
    transitions:
      - {to: free, guard: x - b, direction: falling}
  free:
    description: free flight in the backlash, |x| < b, no spring force
    definitions:
      Fk: 0
      Ep: 0
    transitions:
      - {to: contact_pos, guard: x - b, direction: rising}
      - {to: contact_neg, guard: x + b, direction: falling}
  contact_neg:
    description: back-flank contact, x <= -b, spring force k (x + b)
    definitions:
      Fk: k*(x + b)
      Ep: k*(x + b)**2/2
    transitions:
      - {to: free, guard: x + b, direction: rising}
