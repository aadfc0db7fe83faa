"""Energy-conserving integration: velocity Verlet, and the time step it needs.

Two routes give the same trajectory (positions agree to round-off):

* OpenMM's ``VerletIntegrator`` is leapfrog: its ``State`` velocities lag the positions
  by half a step, v(t - dt/2).  The package synchronises them where they are read,
  v(t) = v(t - dt/2) + (dt/2) f(t)/m (:func:`openmm_granular.engine.reports.state.read_state`).
* :class:`VelocityVerletIntegrator` (a ``CustomIntegrator``) keeps v(t) synchronous
  directly, at a measured extra cost per step (see ``benchmarks/``).

Reduced units throughout: time in τ = σ (m/K)^{1/2}, velocities in σ/τ.
"""

from __future__ import annotations

import math

import numpy as np
import openmm
from openmm import unit

from .forces import HERTZ_ALPHA

__all__ = [
    "VelocityVerletIntegrator",
    "velocity_lag",
    "collision_time",
    "default_timestep",
    "check_timestep",
    "STEPS_PER_COLLISION",
    "MIN_STEPS_PER_COLLISION",
]

#: Default number of time steps per Hertz two-body collision (dt = t_c / this).
STEPS_PER_COLLISION = 300

#: Coarsest allowed resolution of a collision: dt > t_c / this is refused.
MIN_STEPS_PER_COLLISION = 10

_MARKER = "granular_velocity_verlet"


class VelocityVerletIntegrator(openmm.CustomIntegrator):
    """Velocity Verlet with velocities synchronous with positions.

    ``v += dt/2 f/m; x += dt v; v += dt/2 f/m`` (one force evaluation per step).  The
    global variable ``granular_velocity_verlet`` marks it, so that it is recognised even
    after an XML round trip, when the Python subclass is lost.  All quantities in
    reduced units (σ = m = K = 1).

    Parameters
    ----------
    timestep : float
        Time step, in τ.

    Examples
    --------
    A head-on collision of two equal beads (300 steps per collision): the velocities
    are exchanged and the kinetic energy is recovered.

    >>> import openmm_granular as g
    >>> from openmm_granular.engine.law.integrators import default_timestep
    >>> p = g.chain(2)
    >>> sim = g.make_simulation(p, dt=default_timestep(0.1, p.masses), platform="Reference",
    ...                         integrator="velocity-verlet", contact_force="custom")
    >>> isinstance(sim.integrator, g.VelocityVerletIntegrator)
    True
    >>> g.set_velocities(sim, [[0.1, 0.0], [0.0, 0.0]])
    >>> sim.step(400)
    >>> s = g.read_state(sim)
    >>> bool(abs(s.velocities[0, 0]) < 1e-6), round(float(s.velocities[1, 0]), 6)
    (True, 0.1)
    >>> round(s.kinetic_energy, 6), s.potential_energy
    (0.005, 0.0)
    """

    def __init__(self, timestep):
        super().__init__(float(timestep))
        self.addGlobalVariable(_MARKER, 1.0)
        self.addUpdateContextState()
        self.addComputePerDof("v", "v + 0.5*dt*f/m")
        self.addComputePerDof("x", "x + dt*v")
        self.addComputePerDof("v", "v + 0.5*dt*f/m")


def _is_velocity_verlet(integrator):
    if not isinstance(integrator, openmm.CustomIntegrator):
        return False
    names = [integrator.getGlobalVariableName(k) for k in range(integrator.getNumGlobalVariables())]
    return _MARKER in names


def velocity_lag(integrator):
    """How far a ``State``'s velocities lag its positions, in τ.

    All quantities in reduced units (σ = m = K = 1).

    Parameters
    ----------
    integrator : openmm.Integrator
        ``VerletIntegrator`` or the plugin's leapfrog
        (:func:`openmm_granular.engine.law.plugin.verlet_integrator`): lag dt/2;
        :class:`VelocityVerletIntegrator` or the plugin's velocity Verlet: lag 0.

    Returns
    -------
    float
        The lag, in τ.

    Examples
    --------
    >>> import openmm
    >>> from openmm_granular.engine.law.integrators import VelocityVerletIntegrator, velocity_lag
    >>> velocity_lag(openmm.VerletIntegrator(0.002))
    0.001
    >>> velocity_lag(VelocityVerletIntegrator(0.002))
    0.0
    """
    from .plugin import is_native_verlet

    if _is_velocity_verlet(integrator) or is_native_verlet(integrator, synchronous=True):
        return 0.0
    if isinstance(integrator, openmm.VerletIntegrator) or is_native_verlet(integrator):
        return 0.5 * integrator.getStepSize().value_in_unit(unit.picosecond)
    raise TypeError(
        f"{type(integrator).__name__} is not an energy-conserving integrator this package "
        f"knows; use openmm.VerletIntegrator or VelocityVerletIntegrator"
    )


def _hertz_collision_integral(alpha):
    """∫_0^1 du / sqrt(1 - u^α) = √π Γ(1 + 1/α) / Γ(1/2 + 1/α)."""
    return math.sqrt(math.pi) * math.gamma(1 + 1 / alpha) / math.gamma(0.5 + 1 / alpha)


def collision_time(speed, *, reduced_mass=0.5, K=1.0, alpha=HERTZ_ALPHA):
    """Duration of a two-body collision under V = K (δ/σ)^α, σ = 1.

    All quantities in reduced units (σ = m = K = 1).

    Parameters
    ----------
    speed : float
        Relative approach speed, in σ/τ.
    reduced_mass : float
        μ = m_1 m_2/(m_1 + m_2), in m (1/2 for two mean grains).
    K, alpha : float
        The contact law: its energy scale, in K, and its exponent (dimensionless).

    Returns
    -------
    float
        t_c = 2 (δ_max / v) ∫_0^1 du/√(1 - u^α), with δ_max = (μ v²/2K)^{1/α}, in τ.
        For α = 5/2 the integral is 1.4716; t_c ∝ v^{-1/5}.

    Examples
    --------
    Two mean grains meeting at 1 σ/τ touch for about 1.69 τ; a collision 32 times slower
    lasts twice as long:

    >>> import openmm_granular as g
    >>> round(g.collision_time(1.0), 6)
    1.690468
    >>> round(g.collision_time(1.0 / 32) / g.collision_time(1.0), 6)
    2.0
    """
    if not (np.isfinite(speed) and speed > 0):
        raise ValueError(f"speed={speed!r} must be a finite velocity > 0 (in σ/τ)")
    delta_max = (reduced_mass * speed**2 / (2.0 * K)) ** (1.0 / alpha)
    return 2.0 * delta_max / speed * _hertz_collision_integral(alpha)


def _min_reduced_mass(masses):
    m = np.sort(np.asarray(masses, float))
    return m[0] * m[1] / (m[0] + m[1]) if m.size > 1 else 0.5 * m[0]


def default_timestep(speed, masses, *, K=1.0, alpha=HERTZ_ALPHA,
                     steps_per_collision=STEPS_PER_COLLISION):
    """Time step t_c / ``steps_per_collision`` for the lightest pair hit at ``speed``.

    All quantities in reduced units (σ = m = K = 1).

    Parameters
    ----------
    speed : float
        Largest relative speed expected (the impact speed U_p), in σ/τ.
    masses : array_like
        Grain masses, in m; the two lightest set the reduced mass.
    K, alpha : float
        The contact law: its energy scale, in K, and its exponent (dimensionless).
    steps_per_collision : float
        Resolution of a collision, in steps per t_c.

    Returns
    -------
    float
        Time step, in τ.

    Examples
    --------
    For equal unit masses the lightest pair has μ = 1/2, and dt resolves its collision by
    300 steps:

    >>> import numpy as np
    >>> import openmm_granular as g
    >>> dt = g.default_timestep(0.01, np.ones(4))
    >>> round(float(dt), 6), round(float(g.collision_time(0.01) / dt), 6)
    (0.014154, 300.0)
    """
    return collision_time(speed, reduced_mass=_min_reduced_mass(masses), K=K,
                          alpha=alpha) / steps_per_collision


def check_timestep(dt, speed, masses, *, K=1.0, alpha=HERTZ_ALPHA):
    """Refuse a time step that resolves a collision by fewer than 10 steps.

    Velocity Verlet is unstable for a harmonic contact above dt = 2/ω, about t_c/1.6; the
    stiffening Hertz contact is worse, and the energy error of a coarse step is already
    percent-level at t_c/10, so that is the limit.

    Raises
    ------
    ValueError
        Naming ``dt``, its value and the allowed range.

    Examples
    --------
    At U_p = 0.01 a collision of mean grains lasts t_c ≈ 4.25 τ: dt = 0.1 τ is accepted,
    dt = 1 τ (fewer than 10 steps per collision) is refused.

    >>> import numpy as np
    >>> from openmm_granular.engine.law.integrators import check_timestep
    >>> check_timestep(0.1, 0.01, np.ones(4))
    0.1
    >>> check_timestep(1.0, 0.01, np.ones(4))  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    ValueError: dt=1 τ is beyond the stability limit: ...
    """
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt={dt!r} must be a finite time step > 0 (in τ)")
    limit = default_timestep(speed, masses, K=K, alpha=alpha,
                             steps_per_collision=MIN_STEPS_PER_COLLISION)
    if dt > limit:
        raise ValueError(
            f"dt={dt:g} τ is beyond the stability limit: a collision at speed {speed:g} "
            f"lasts t_c = {limit * MIN_STEPS_PER_COLLISION:.4g} τ, and dt must be <= "
            f"t_c/{MIN_STEPS_PER_COLLISION} = {limit:.4g} τ"
        )
    return float(dt)
