"""Analytic results the simulations are checked against.

Reduced units throughout: σ, m, K, τ = σ (m/K)^{1/2}.
"""

from __future__ import annotations

import numpy as np

__all__ = ["nesterenko_speed", "nesterenko_width", "NESTERENKO_PREFACTOR"]

#: V_s = NESTERENKO_PREFACTOR * v_m^{1/5} for V = K (δ/σ)^{5/2}, K = σ = m = 1.
NESTERENKO_PREFACTOR = (16.0 / 25.0) ** 0.2 * (5.0 / 2.0) ** 0.4


def nesterenko_speed(max_velocity, *, K=1.0, mass=1.0):
    """Speed of Nesterenko's solitary wave in a Hertz chain, long-wavelength theory.

    Parameters
    ----------
    max_velocity : array_like
        v_m, the largest bead velocity in the wave, in σ/τ.
    K : float
        Energy scale of V(δ) = K (δ/σ)^{5/2}, in K.
    mass : float
        Bead mass, in m.

    Returns
    -------
    ndarray
        V_s = (16/25)^{1/5} c^{4/5} v_m^{1/5}, in σ/τ.

    Notes
    -----
    With bead force f = A δ^{3/2}, A = (5/2) K / σ^{5/2}, the long-wave equation
    u_tt = -c² ∂_x[(-u_x)^{3/2} + (a²/10)(-u_x)^{1/4} ∂_x²(-u_x)^{5/4}] has
    c² = A a^{5/2}/m and the solution -u_x = (5V²/4c²)² cos⁴(√10 ξ / 5a); the particle
    velocity v = V (-u_x) gives V_s above.  ≈ 1.3195 v_m^{1/5} for K = σ = m = 1.

    References
    ----------
    V. F. Nesterenko, J. Appl. Mech. Tech. Phys. 24, 733 (1983), doi:10.1007/BF00905892;
    V. F. Nesterenko, Dynamics of Heterogeneous Materials (Springer, 2001), ch. 1.
    """
    c2 = 2.5 * K / mass  # A a^{5/2} / m with A = (5/2) K / a^{5/2}
    return (16.0 / 25.0) ** 0.2 * c2**0.4 * np.asarray(max_velocity, float) ** 0.2


def nesterenko_width(*, diameter=1.0):
    """Full support of Nesterenko's solitary wave, π 5a/√10 ≈ 4.97 a, in σ."""
    return np.pi * 5.0 * diameter / np.sqrt(10.0)
