"""openmm-granular: fragile granular matter (Hertzian disks at zero pressure) in OpenMM.

Reproduces the simulations of N. Upadhyaya, L. R. Gómez and V. Vitelli, "Soliton
attenuation and emergent hydrodynamics in fragile matter".

Reduced units throughout: mean diameter σ = 1, mean mass m = 1, contact stiffness K = 1,
time τ = σ (m/K)^{1/2}.  OpenMM's nm, amu, kJ/mol and ps map onto σ, m, K and τ exactly.
"""

__version__ = "0.1.0"

from .contacts import find_contacts
from .forces import hertz_energy, hertz_force, hertz_force_magnitude
from .impulse import Bins, impulse_velocities
from .integrators import VelocityVerletIntegrator, collision_time, default_timestep
from .jamming import JammingError, jammed, open_x
from .lattices import chain, hexagonal
from .packing import Packing, PackingError, load_packing, save_packing
from .reporters import (BinnedVelocityReporter, CheckpointReporter, CurrentDensityReporter,
                        DomainError, ThermoReporter, TrajectoryReporter)
from .run import ImpulseRun, resume_run, run_impulse
from .runfile import load_run, to_xarray
from .simulation import make_simulation, read_state, set_velocities
from .system import PlatformError, build_system, get_platform

__all__ = [
    "Packing", "PackingError", "hexagonal", "chain", "jammed", "open_x", "JammingError",
    "save_packing", "load_packing",
    "hertz_energy", "hertz_force_magnitude", "hertz_force", "build_system", "get_platform",
    "PlatformError", "VelocityVerletIntegrator", "collision_time", "default_timestep",
    "make_simulation", "read_state", "set_velocities", "Bins", "impulse_velocities",
    "BinnedVelocityReporter", "CurrentDensityReporter", "ThermoReporter",
    "TrajectoryReporter", "CheckpointReporter", "DomainError", "run_impulse", "resume_run",
    "ImpulseRun", "load_run", "to_xarray", "find_contacts",
]

__citation__ = """N. Upadhyaya, L. R. Gómez, V. Vitelli, "Soliton attenuation and emergent
hydrodynamics in fragile matter"."""
