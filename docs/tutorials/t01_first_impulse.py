"""
The first impulse, and its run file
===================================

A hexagonal lattice with weak mass disorder is hit on its first layer at U_p = 0.01 σ/τ;
the bin-averaged velocity v_x(x, t) streams into an HDF5 run file while the run goes.
The same run is then read back three ways: as a :class:`~openmm_granular.Run`, slice
by slice with :class:`~openmm_granular.RunFile`, and as an xarray Dataset.  Reduced
units: σ, m, K, τ.
"""

import tempfile
from pathlib import Path

import h5py
import matplotlib.pyplot as plt
import numpy as np

import openmm_granular as g

folder = Path(tempfile.mkdtemp())
packing = g.hexagonal(80, 6, mass_disorder=0.05, seed=1)   # N = 480, ε = 0.05
run = g.run_impulse(packing, 0.01, duration=100.0, output=folder / "run.h5")
print(run.summary())

# %%
# The profile: one row per report, one column per bin (one layer each, √3/2 σ wide).
vx = run.streams["bins"]["vx"]
t = run.streams["bins"]["time"]
x = run.bins.centers
fig, ax = plt.subplots(figsize=(6, 3.5))
for i, k in enumerate(np.linspace(0, len(t) - 1, 6).astype(int)):
    ax.plot(x, vx[k] / 0.01 + 0.3 * i, label=f"t = {t[k]:.0f} τ")  # offset 0.3 a frame
ax.set_xlabel("x (σ)")
ax.set_ylabel("v_x / U_p (offset by time)")
ax.legend(fontsize=7)
fig.tight_layout()

# %%
# Read back: the whole run, a slice of one stream, or plain h5py.
again = g.load_run(folder / "run.h5")
with g.RunFile(folder / "run.h5") as f:
    last = f.stream("bins", rows=slice(-5, None))
    print(f.complete, f.streams, last["vx"].shape, f.final["step"])
with h5py.File(folder / "run.h5", "r") as f:
    print(f["bins/vx"].attrs["units"], f["parameters"].attrs["impact_speed"])
np.testing.assert_array_equal(again["bins"]["vx"], vx)

# %%
# As an xarray Dataset on a time axis (``pip install "openmm-granular[xarray]"``).
ds = g.to_xarray(again, "thermo")
print(ds["drift"].max().item())
