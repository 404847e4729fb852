# Harmonically forced oscillator with a rigid stop: the classical impact oscillator.
#
#     m x'' + c x' + k x = A cos(omega t),    impact when x reaches d (x' > 0):
#     x' -> -e x'  (Newton's restitution law, 0 < e <= 1)
#
#   x      displacement of the mass, m;  v = x' its velocity, m/s
#   d      gap to the stop, m (the stop is at x = d > 0)
#   e      coefficient of restitution
#   A      force amplitude, N;  omega  forcing frequency, rad/s
# Source: the standard model of impact-oscillator studies (e.g. Nordmark,
# J. Sound Vib. 145 (1991) 279-297; Budd & Dux; di Bernardo et al., Piecewise-
# smooth Dynamical Systems, 2008, ch. 2); written for pwsys from Newton's law.
#
# Closed form of the grazing condition: without impacts the steady state is the
# linear response x(t) = X cos(omega t - phi) with
#     X = A / sqrt((k - m omega^2)^2 + (c omega)^2);
# it touches the stop (grazing) when X = d. With the defaults (m = k = 1,
# c = 0.1, A = 0.5, d = 1) that happens at omega = 0.71069 and 1.21857 rad/s
# (the roots of (1 - w^2)^2 + 0.01 w^2 = 0.25); in between the orbit impacts.
#
# Energy outputs: energy = kinetic + spring potential; power_in - power_loss is
# its rate between impacts (an impact takes (1 - e^2) of the kinetic energy).

model: impact
description: >
  Impact oscillator: a linear oscillator under harmonic force with a rigid stop at
  x = d and Newton's restitution law (coefficient e).
source: the standard impact oscillator (Nordmark 1991; di Bernardo et al. 2008, ch. 2)

parameters:
  m:     {value: 1.0, unit: kg, positive: true, description: mass}
  c:     {value: 0.1, unit: N s/m, min: 0, description: viscous damping}
  k:     {value: 1.0, unit: N/m, positive: true, description: stiffness}
  A:     {value: 0.5, unit: N, min: 0, description: force amplitude}
  d:     {value: 1.0, unit: m, positive: true, description: gap to the stop}
  e:     {value: 0.8, positive: true, max: 1, description: coefficient of restitution}
  omega: {value: 0.5, unit: rad/s, positive: true, description: forcing frequency}

states:
  x: {unit: m, description: displacement}
  v: {unit: m/s, description: velocity}

inputs:
  F: {value: A*cos(omega*t), unit: N, description: harmonic force}

flow:
  x: v
  v: (F - c*v - k*x)/m

outputs:
  gap: {value: d - x, unit: m}
  energy: {value: m*v**2/2 + k*x**2/2, unit: J}
  power_in: {value: F*v, unit: W}
  power_loss: {value: c*v**2, unit: W}

initial:
  mode: free
  time: 0
  state: {x: 0, v: 0}

modes:
  free:
    description: free flight (x < d); the stop is reached when x rises through d
    transitions:
      - to: free
        name: impact
        guard: x - d
        direction: rising
        reset: {v: -e*v}
