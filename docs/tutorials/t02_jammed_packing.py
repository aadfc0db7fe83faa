"""
A jammed packing and its impulse
================================

A bidisperse packing jammed at P = 1e-6 K/σ² (FIRE 2.0 with pressure control), cut open
in x, and hit on its leftmost bin: the leading pulse decays as it goes, and
:func:`~openmm_granular.analysis.attenuation.profile_of_run` measures its amplitude
against grains travelled.  Reduced units: σ, m, K, τ.
"""

import matplotlib.pyplot as plt

import openmm_granular as g
from openmm_granular.analysis.attenuation import profile_of_run

packing = g.jammed(300, 1e-6, aspect=4.0, seed=0)
print({k: round(v, 4) for k, v in packing.params.items() if k in ("phi", "pressure", "z")})
opened = g.open_x(packing, room=(10.0, 10.0))
run = g.run_impulse(opened, 0.01, duration=60.0, interval=40)
profile = profile_of_run(run, spacing=1.0)

fig, ax = plt.subplots(figsize=(5, 3.5))
use = profile.usable
ax.loglog(profile.distance[use], profile.amplitude[use] / 0.01, "o-", ms=3)
ax.set_xlabel("grains travelled n")
ax.set_ylabel("leading amplitude / U_p")
ax.set_title(f"jammed, N = {packing.n}, φ = {packing.params['phi']:.3f}", fontsize=9)
fig.tight_layout()
