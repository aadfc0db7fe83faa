"""The engine: packings, the Hertz contact law in OpenMM, runs and their files.

Data flows one way through its rooms: builders make a :class:`~.packing.Packing`
(``lattices``: hexagonal lattices and chains; ``jamming``: jammed packings, minimised by
``fire``), the contact law (``forces``: the one-sided Hertz law, its numpy reference and
OpenMM ``CustomNonbondedForce``; ``plugin``: the native Hertz force and Verlet
integrator, with their C++ in ``cpp/``) and ``system`` turn it into an OpenMM
``System``; ``integrators`` and ``simulation`` integrate it; ``impulse`` sets the
initial kick and the bins; ``reporters`` stream what the analysis needs into the run
file (``runwriter`` writes it, ``runfile`` reads it, ``integrity`` checks a file before
it is read); ``run`` puts these together into one impulse run
(:class:`~.run.RunSpec` → :class:`~.runfile.Run`); ``strain`` drives a periodic box
through a shear strain (``sheared``: the sheared box's contacts and σ_xy).  ``contacts``
and ``observables`` are the pure-array measurements the reporters make while a run goes.

Modules that need no OpenMM (``packing``, ``lattices``, ``contacts``, ``observables``,
``impulse``, ``runfile``, ``integrity``) never import it: the analysis builds on them
alone.  Names are loaded on first use, so ``import openmm_granular.engine.packing`` does
not start OpenMM.

Reduced units throughout: mean diameter σ = 1, mean mass m = 1, contact stiffness K = 1,
time τ = σ (m/K)^{1/2}.
"""

import importlib
import importlib.util

#: Every public name of the engine and the module that defines it.
EXPORTS = {
    "Packing": "packing", "PackingError": "packing", "save_packing": "packing",
    "load_packing": "packing",
    "hexagonal": "lattices", "chain": "lattices",
    "jammed": "jamming", "open_x": "jamming", "JammingError": "jamming",
    "find_contacts": "contacts",
    "hertz_energy": "forces", "hertz_force_magnitude": "forces", "hertz_force": "forces",
    "ContactLaw": "forces",
    "build_system": "system", "get_platform": "system", "PlatformError": "system",
    "VelocityVerletIntegrator": "integrators", "collision_time": "integrators",
    "default_timestep": "integrators",
    "make_simulation": "simulation", "read_state": "simulation",
    "set_velocities": "simulation",
    "Bins": "impulse", "impulse_velocities": "impulse",
    "BinnedVelocityReporter": "reporters", "CurrentDensityReporter": "reporters",
    "ThermoReporter": "reporters", "TrajectoryReporter": "reporters",
    "CheckpointReporter": "reporters", "DomainError": "reporters",
    "RunSpec": "run", "Run": "run", "run_impulse": "run", "resume_run": "run",
    "ImpulseRun": "run",
    "RunFile": "runfile", "load_run": "runfile", "to_xarray": "runfile",
}

__all__ = list(EXPORTS)


def __getattr__(name):
    module = EXPORTS.get(name)
    if module is None:  # a room of the engine, imported on first use
        if importlib.util.find_spec(f"{__name__}.{name}") is None:
            raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
        value = importlib.import_module(f"{__name__}.{name}")
        globals()[name] = value
        return value
    value = getattr(importlib.import_module(f"{__name__}.{module}"), name)
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__))
