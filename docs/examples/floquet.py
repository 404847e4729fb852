"""A periodic steady state of the driveline, its Floquet multipliers, and where they
come from: the eigenvalues of the one-period Jacobian of a plain simulation.

Run it anywhere: ``python floquet.py``.
"""

import numpy as np

import pwsys

model = pwsys.load("driveline")
orbit = pwsys.steady_state(model, params={"f": 7})  # shooting: Newton on the period map
print(f"{orbit.method}: period {orbit.period:.6f} s, {orbit.transitions_per_period:g} "
      f"transitions per period, residual {orbit.residual:.1e}")
print("sequence:", ", ".join(orbit.sequence))
print("active states:", ", ".join(orbit.active_states))
for mu in orbit.floquet_multipliers:
    print(f"  Floquet multiplier {mu.real:+.8f} (|mu| = {abs(mu):.8f})")
print("stable:", orbit.stable)

# One period from the orbit's start comes back to it: every state but the cyclic delta1,
# which advances by the mean slip. sensitivity=True also gives d x(t0 + T) / d x(t0),
# the product of the mode exponentials and the saltation matrices of the events.
run = pwsys.simulate(model, orbit.t0 + orbit.period, params={"f": 7}, t0=orbit.t0,
                     x0=orbit.x0, mode=orbit.mode0, sensitivity=True)
for name, start, end in zip(orbit.state_names, orbit.x0, run.final_state, strict=True):
    print(f"  {name:>10}: {start:+.10f} -> {end:+.10f}")
eigenvalues = np.sort_complex(np.linalg.eigvals(run.jacobian))
print("eigenvalues of the one-period Jacobian:", np.array2string(eigenvalues.real, precision=8))
# The cyclic delta1 adds the eigenvalue 1 (a shift of delta1 stays a shift); the others
# are the orbit's multipliers.
