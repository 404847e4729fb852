"""A model built in Python instead of a file: a chain of n masses with a friction damper
at its root, generated for n = 1, 2, 3 and swept in frequency.

Run it anywhere: ``python python_model.py``.
"""

import numpy as np

import pwsys


def chain(n: int) -> dict:
    """n masses in a row between springs k (the first one tied to a wall), a dry-friction
    contact Fs on the first mass, a harmonic force on the last one."""
    x = [f"x{i}" for i in range(1, n + 1)]
    v = [f"v{i}" for i in range(1, n + 1)]
    # Spring and damper forces on mass i from its neighbours (the wall left of mass 1).
    force = []
    for i in range(n):
        left = f"k*({x[i - 1]} - {x[i]}) + c*({v[i - 1]} - {v[i]})" if i else \
            f"-k*{x[0]} - c*{v[0]}"
        right = f" + k*({x[i + 1]} - {x[i]}) + c*({v[i + 1]} - {v[i]})" if i < n - 1 else ""
        force.append(left + right + (" + F" if i == n - 1 else ""))
    slip = {"guard": "v1", "reset": {"v1": 0}}
    return {
        "model": f"chain{n}",
        "parameters": {"m": 1.0, "k": 1.0, "c": 0.02, "Fs": 0.3, "F0": 0.5, "w": 0.5},
        "states": {name: {} for pair in zip(x, v, strict=True) for name in pair},
        "inputs": {"F": "F0*cos(w*t)"},
        "definitions": {"Fnet": force[0]},  # every force on mass 1 but friction
        "flow": {**{xi: vi for xi, vi in zip(x, v, strict=True)},
                 "v1": "(Fnet - Ff)/m",
                 **{v[i]: f"({force[i]})/m" for i in range(1, n)}},
        "outputs": {"Ff": "Ff"},
        "initial": {"mode": "stick"},
        "modes": {
            "stick": {"definitions": {"Ff": "Fnet"}, "flow": {"x1": 0, "v1": 0},
                      "transitions": [
                          {"to": "slip_pos", "guard": "Fnet - Fs", "direction": "rising"},
                          {"to": "slip_neg", "guard": "Fnet + Fs", "direction": "falling"}]},
            "slip_pos": {"definitions": {"Ff": "Fs"}, "transitions": [
                {**slip, "to": "stick", "direction": "falling", "condition": "Fnet >= -Fs"},
                {**slip, "to": "slip_neg", "direction": "falling", "condition": "Fnet < -Fs"}]},
            "slip_neg": {"definitions": {"Ff": "-Fs"}, "transitions": [
                {**slip, "to": "stick", "direction": "rising", "condition": "Fnet <= Fs"},
                {**slip, "to": "slip_pos", "direction": "rising", "condition": "Fnet > Fs"}]},
        },
    }


frequencies = np.linspace(0.2, 2.0, 37)
for n in (1, 2, 3):
    model = pwsys.build(chain(n), name=f"chain({n})")  # checked exactly as a file is
    curve = pwsys.sweep(model, "w", frequencies)
    amplitude = (curve.metric(f"x{n}", "max") - curve.metric(f"x{n}", "min")) / 2
    slips = np.array([p.transitions_per_period for p in curve.points]) > 0
    peak = np.argmax(amplitude)
    print(f"n = {n}: {len(model.state_names)} states; largest amplitude of x{n} "
          f"{amplitude[peak]:.4f} at w = {frequencies[peak]:.2f}; the damper slips at "
          f"{slips.sum()} of {len(frequencies)} frequencies, all orbits periodic: "
          f"{all(p.converged for p in curve.points)}")
