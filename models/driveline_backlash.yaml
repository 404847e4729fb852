# The Duan & Singh driveline with gear backlash: the torque-converter clutch
# (dry friction) and a gear mesh with free play, as a torsional network.
#
# Source: the paper's 3dof driveline (Duan & Singh, J. Sound Vib. 289 (2006)
# 657-688, Table 1) with the spring K now ending on a gear of inertia Ig that
# meshes with the rest of the driveline I3 through a backlash element (contact
# stiffness km, damping cm in contact, total free play 2 b). Not in the paper:
# a new case, written for pwsys. With the mean load Tm the mesh rests on its
# drive flank; the pulsating torque Tp unloads it at some frequencies (contact
# loss, impacts on either flank) while the clutch sticks and slips.
#
# Chain: J1 (I1, engine torque Te) -tcc- J2 (I2) -K- Jg (Ig) -mesh- J3 (I3, drag TD);
# the fluid path C acts between J1 and J3 as in the paper.

model: driveline_backlash
description: >
  Duan & Singh driveline with a gear mesh with backlash between the spring and
  the reflected vehicle inertia: clutch stick-slip and mesh contact loss.
source: Duan & Singh (2006) Table 1, with a backlash element added (new case)

parameters:
  I1:  {value: 0.20, unit: kg m^2, positive: true, description: flywheel + front cover + impeller}
  I2:  {value: 0.02, unit: kg m^2, positive: true, description: friction shoe assembly}
  Ig:  {value: 0.05, unit: kg m^2, positive: true, description: gear between spring and mesh}
  I3:  {value: 6.6,  unit: kg m^2, positive: true, description: reflected rest of the driveline}
  C:   {value: 1.0,  unit: N m s/rad, min: 0, description: viscous damping of the fluid path}
  K:   {value: 1010, unit: N m/rad, positive: true, description: torsional stiffness}
  km:  {value: 10000, unit: N m/rad, positive: true, description: mesh contact stiffness}
  cm:  {value: 2.0,  unit: N m s/rad, min: 0, description: mesh damping in contact}
  b:   {value: 0.01, unit: rad, positive: true, description: half the free play of the mesh}
  Tsf: {value: 350,  unit: N m, min: 0, description: friction torque of the clutch}
  Tm:  {value: 100,  unit: N m, description: mean engine torque (= drag TD)}
  Tp:  {value: 250,  unit: N m, description: amplitude of the pulsating engine torque}
  f:   {value: 7,    unit: Hz, positive: true, description: excitation frequency}

inputs:
  Te: {value: Tm + Tp*sin(2*pi*f*t), unit: N m, description: engine torque}
  TD: {value: Tm, unit: N m, description: drag load}

network:
  inertias: {J1: I1, J2: I2, Jg: Ig, J3: I3}
  torques: {J1: Te, J3: -TD}
  clutches:
    tcc: {between: [J1, J2], kinetic: Tsf}
  backlash:
    mesh: {between: [Jg, J3], stiffness: km, damping: cm, backlash: 2*b}
  springs:
    K: {between: [J2, Jg], stiffness: K}
  dampers:
    C: {between: [J1, J3], damping: C}

initial:   # static equilibrium under the mean load, the mesh on its drive flank
  state: {K_phi_rel: Tm/K, mesh_phi_rel: b + Tm/km}
