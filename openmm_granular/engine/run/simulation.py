"""An ``openmm.app.Simulation`` of a packing: its system, integrator and platform.

The state it holds is read and written synchronously by
:mod:`openmm_granular.engine.reports.state` (:func:`~.state.read_state`,
:func:`~.state.set_velocities`).

Reduced units throughout: σ, m, K, τ = σ (m/K)^{1/2}.
"""

from __future__ import annotations

import numpy as np
import openmm
from openmm import app

from ..law.forces import HERTZ_ALPHA
from ..law.integrators import VelocityVerletIntegrator
from ..law.plugin import HOST_PLATFORMS, resolve, verlet_integrator
from ..law.system import DEFAULT_PLATFORM, build_system, get_platform, platform_name
from ..reports.state import _to_3d

__all__ = ["make_simulation", "INTEGRATORS"]

#: Names accepted by :func:`make_simulation` for its ``integrator``.
INTEGRATORS = ("verlet", "velocity-verlet")


def make_simulation(packing, *, dt, platform=DEFAULT_PLATFORM, precision=None, threads=None,
                    integrator="verlet", K=1.0, alpha=HERTZ_ALPHA, max_overlap=0.1,
                    contact_force=None):
    """An ``openmm.app.Simulation`` of a packing, at rest, positions set.

    All quantities in reduced units (σ = m = K = 1).

    Parameters
    ----------
    packing : Packing
    dt : float
        Time step, in τ (see :func:`openmm_granular.engine.law.integrators.default_timestep`).
    platform : str
        OpenMM platform name (Reference, CPU, OpenCL, CUDA, HIP), or ``"auto"`` (default:
        :func:`openmm_granular.engine.law.system.platform_name`).
    precision : {"single", "mixed", "double"}, optional
        See :func:`openmm_granular.engine.law.system.get_platform`.
    threads : int, optional
        CPU threads.
    integrator : {"verlet", "velocity-verlet"}
        Leapfrog Verlet (velocities synchronised when read) or velocity Verlet (v(t) in
        the State, so that reporters need no forces); both give the same trajectory.  With
        the plugin's force on Reference or CPU, either runs in the plugin
        (:func:`openmm_granular.engine.law.plugin.verlet_integrator`, a few times cheaper per
        step than OpenMM's; its velocity Verlet costs ~7 % more per step than its leapfrog
        at N = 4000); otherwise they are ``openmm.VerletIntegrator`` and
        :class:`VelocityVerletIntegrator` (a ``CustomIntegrator``).
    K, alpha : float
        The contact law: its energy scale, in K, and its exponent (dimensionless; see
        :func:`openmm_granular.engine.law.forces.hertz_force`).
    max_overlap : float
        Largest accepted relative overlap δ_ij/σ_ij in the packing (dimensionless).
    contact_force : {"auto", "custom", "plugin"}, optional
        The Hertz force's implementation (:func:`openmm_granular.engine.law.plugin.resolve`; default
        ``$GRANULAR_CONTACT_FORCE`` or ``"auto"``: the native plugin on Reference and CPU,
        with the plugin's integrators).

    Returns
    -------
    openmm.app.Simulation

    Examples
    --------
    >>> from openmm import unit
    >>> import openmm_granular as g
    >>> simulation = g.make_simulation(g.hexagonal(10, 4), dt=0.01, platform="Reference")
    >>> simulation.context.getPlatform().getName(), simulation.system.getNumParticles()
    ('Reference', 40)
    >>> simulation.integrator.getStepSize().value_in_unit(unit.picosecond)  # ps ≡ τ
    0.01
    """
    if integrator not in INTEGRATORS:
        raise ValueError(f"integrator={integrator!r} is unknown; use one of {INTEGRATORS}")
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt={dt!r} must be a finite time step > 0 (in τ)")
    platform = platform_name(platform)
    plat, properties = get_platform(platform, precision=precision, threads=threads)
    contact_force = resolve(contact_force, platform)
    system, topology = build_system(packing, K=K, alpha=alpha, max_overlap=max_overlap,
                                    contact_force=contact_force, threads=threads or 1)
    if contact_force == "plugin" and platform in HOST_PLATFORMS:  # without OpenMM's overhead
        integ = verlet_integrator(float(dt), synchronous=integrator == "velocity-verlet")
    elif integrator == "velocity-verlet":
        integ = VelocityVerletIntegrator(float(dt))
    else:
        integ = openmm.VerletIntegrator(float(dt))
    simulation = app.Simulation(topology, system, integ, plat, properties)
    simulation.context.setPositions(_to_3d(packing.positions))
    simulation.context.setVelocities(np.zeros((packing.n, 3)))
    return simulation
