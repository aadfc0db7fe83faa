"""
The spectra of a fluctuating state
==================================

A small periodic jammed packing is hit hard (its net momentum removed), the solitary
wave breaks up into a fluctuating state, and the longitudinal current correlations give
P_l(k, ω), the dispersion and the half-widths (:func:`~openmm_granular.analysis.fluid.
analyse`).  A box this small (N = 64) resolves only three wavenumbers: the paper's state
is N = 4000.  Reduced units: σ, m, K, τ.
"""

import warnings

import matplotlib.pyplot as plt
import numpy as np

import openmm_granular as g
from openmm_granular.analysis.fluid import analyse
from openmm_granular.analysis.spectra import longitudinal, power_spectrum

packing = g.jammed(64, 1e-6, aspect=4.0, force_tolerance=1e-2, seed=0)
dt = g.default_timestep(0.3, packing.masses) * 3.0  # t_c/100 at U_p, as in Fig. 3
with warnings.catch_warnings():
    warnings.simplefilter("ignore")  # the first collisions overlap grains beyond 0.1 σ
    run = g.run_impulse(packing, 0.3, dt=dt, duration=400.0, bin_width=1.0, n_max=3,
                        current_interval=20, interval=200, remove_drift=True, max_overlap=1.0)
result = analyse(run, k_max=1.3)
d = result["longitudinal"]["dispersion"]
pressure, error = result["pressure"]
print(f"P = {pressure:.3g} ± {error:.1g} K/σ²; longitudinal peaks ω(k) = {np.round(d.omega, 3)}")

currents = run.streams["currents"]
on = currents["time"] >= result["t_start"]
spectrum = power_spectrum(longitudinal(currents["j"][on]),
                          float(np.mean(np.diff(currents["time"]))))
w, power = spectrum.folded()
fig, ax = plt.subplots(figsize=(5.5, 3.5))
for i, k in enumerate(currents["k"]):
    ax.semilogy(w, power[:, i], label=f"k = {k:.2f}/σ")
ax.set_xlim(0, 3 * np.nanmax(d.omega))
ax.set_xlabel("ω (1/τ)")
ax.set_ylabel("P_l(k, ω)")
ax.legend(fontsize=7)
fig.tight_layout()
