"""The analysis: pure functions of arrays and run files, no OpenMM.

Rooms: ``fronts`` (the leading pulse and its arrival times in bin profiles), ``fits``
(exponential and power-law fits with errors, the choice of regimes), ``attenuation`` (the
decay of the solitary wave in one run), ``ensemble`` (means and errors over seeds),
``local`` (exponents over sliding windows: how a power law drifts), ``spectra`` (current
correlations, P(k, ω)), ``modes`` (their peaks: dispersion, sound speed, half-widths),
``damping`` (Γ_L(k) over an ensemble of records, in time and in frequency), ``fluid``
(the fluctuating state: pressure, temperature, sound), ``shear`` (the shear modulus from
a strain record), ``theory`` (Nesterenko's wave, the quasi-particle collision model,
shock and energy scalings), ``render`` (pictures of grains from run files and
trajectories) and ``plotting`` (the matplotlib set-up every figure shares).

Everything here reads what the engine wrote (:func:`openmm_granular.engine.runfile.reader.
load_run`, or arrays) and imports only the engine's OpenMM-free modules.  Reduced units
throughout: σ, m, K, τ.
"""
