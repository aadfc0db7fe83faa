"""
Rendering the grains
====================

A run with an mdtraj trajectory beside its run file, drawn as disks to scale coloured by
``|v|/U_p`` at three moments: the solitary wave, its decay, the noisy state it leaves
(:func:`~openmm_granular.analysis.render.snapshots`).  Reduced units: σ, m, K, τ.
"""

import tempfile
from pathlib import Path

import matplotlib.image as mpimg
import matplotlib.pyplot as plt

import openmm_granular as g
from openmm_granular.analysis.render import snapshots

folder = Path(tempfile.mkdtemp())
packing = g.hexagonal(60, 8, mass_disorder=0.3, mass_distribution="truncated", seed=2,
                      room=(5.0, 5.0))
run = g.run_impulse(packing, 0.01, duration=120.0, interval=200,
                    trajectory=folder / "trajectory.h5", trajectory_interval=200,
                    output=folder / "run.h5")
times = snapshots(run.path, folder / "snapshots.png")
print("moments (τ):", [round(t, 1) for t in times])

fig, ax = plt.subplots(figsize=(8, 4))
ax.imshow(mpimg.imread(folder / "snapshots.png"))
ax.axis("off")
fig.tight_layout()
