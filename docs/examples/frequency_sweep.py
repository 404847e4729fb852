"""The driveline's frequency response: a steady-state sweep as a data frame and a figure.

Run it anywhere (the driveline is a bundled model): ``python frequency_sweep.py``.
It prints part of the table and writes ``frequency_sweep.png``.
"""

import numpy as np
from matplotlib.figure import Figure  # drawn to a file: no pyplot, no display needed

import pwsys

model = pwsys.load("driveline")
# One periodic steady state per frequency, each starting from the orbit before it.
curve = pwsys.sweep(model, "f", np.linspace(1, 40, 79))
frame = curve.to_pandas()  # one row per frequency (the index), the units in .attrs
units = frame.attrs["units"]

columns = ["transitions_per_period", "delta2_max", "delta2_min", "Tf_max"]
print(frame[columns].iloc[::8].to_string(float_format="{:.6g}".format))

slipping = frame.index[frame["transitions_per_period"] > 0]
peak = frame["delta2_max"].idxmax()
print(f"the clutch slips from {slipping.min():g} to {slipping.max():g} {units['f']}; "
      f"largest delta2 {frame.loc[peak, 'delta2_max']:.4f} {units['delta2']} at {peak:g} "
      f"{units['f']}")

fig = Figure(figsize=(6, 3.5), layout="tight")
ax = fig.subplots()
ax.axvspan(slipping.min(), slipping.max(), color="0.9", label="stick-slip")
ax.plot(frame.index, frame["delta2_max"], "k-", label="max")
ax.plot(frame.index, frame["delta2_min"], "k--", label="min")
ax.set_xlabel(f"f [{units['f']}]")
ax.set_ylabel(f"delta2 [{units['delta2']}]")
ax.legend(frameon=False)
fig.savefig("frequency_sweep.png", dpi=100)
