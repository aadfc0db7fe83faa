"""
A jammed packing and its impulse
================================

A bidisperse packing of 1000 grains jammed at P = 1e-6 K/σ² (FIRE 2.0 with pressure
control) in a strip 16 times longer than wide, cut open in x, and hit on its leftmost
bin: the leading pulse decays as it goes, and
:func:`~openmm_granular.analysis.attenuation.profile_of_run` measures its amplitude
against grains travelled.  Reduced units: σ, m, K, τ.

The fits leave out the first 10 grains (the impact) and the last 20 before the leading
edge (:data:`~openmm_granular.analysis.attenuation.DEFAULT_SKIP`), so the front must
travel well past 30 grains: at U_p = 0.01 σ/τ it covers about 70 in 300 τ.
"""

import matplotlib.pyplot as plt
import numpy as np

import openmm_granular as g
from openmm_granular.analysis.attenuation import profile_of_run

packing = g.jammed(1000, 1e-6, aspect=16.0, seed=0)
p = packing.params
print(f"φ = {p['phi']:.4f}, P = {p['measured_pressure']:.3g} K/σ², "
      f"Z = {p['contact_number']:.2f}, {p['n_rattlers']} rattlers")
opened = g.open_x(packing, room=(10.0, 10.0))
run = g.run_impulse(opened, 0.01, duration=300.0, interval=40)
profile = profile_of_run(run, spacing=1.0)
use = profile.usable
print(f"the front reached {profile.front_distance[-1]:.0f} grains; "
      f"{use.sum()} grains measured")

# %%
# The amplitude of the leading pulse against grains travelled, with n^{-1/2} (the
# paper's power law in jammed packings) through the first measured point as a guide.

n, amplitude = profile.distance[use], profile.amplitude[use] / 0.01
fig, ax = plt.subplots(figsize=(5, 3.5))
ax.loglog(n, amplitude, "o-", ms=3, label="measured")
ax.loglog(n, amplitude[0] * np.sqrt(n[0] / n), "--", color="0.5", label=r"$n^{-1/2}$")
ax.set_xlabel("grains travelled n")
ax.set_ylabel("leading amplitude / U_p")
ax.set_title(f"jammed, N = {packing.n}, φ = {p['phi']:.3f}, P = 1e-6 K/σ²")
ax.legend()
fig.tight_layout()
