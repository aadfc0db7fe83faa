"""openmm-granular: fragile granular matter (Hertzian disks at zero pressure) in OpenMM.

Reproduces the simulations of N. Upadhyaya, L. R. Gómez and V. Vitelli, "Soliton
attenuation and emergent hydrodynamics in fragile matter".

Three layers, data flowing one way:

- :mod:`openmm_granular.engine`: packings, the Hertz contact law in OpenMM, impulse runs,
  reporters and the run file.  Its public names are this package's (``__all__``).
- :mod:`openmm_granular.analysis`: fronts, decay fits, spectra, the fluctuating state,
  the shear modulus, the theory: pure functions of arrays and run files (no OpenMM).
- :mod:`openmm_granular.workflow`: the product store, Dask clusters and parameter sweeps.
- :mod:`openmm_granular.paper`: the paper's protocols (one registry), figures, claims,
  the report and ``reproduce``.

Messages are Python ``logging`` records of the loggers under ``openmm_granular`` (only
a ``NullHandler`` here: the program decides what is shown; see
:mod:`openmm_granular.workflow.messages`).

Reduced units throughout: mean diameter σ = 1, mean mass m = 1, contact stiffness K = 1,
time τ = σ (m/K)^{1/2}.  OpenMM's nm, amu, kJ/mol and ps map onto σ, m, K and τ exactly.
"""

import importlib
import logging

__version__ = "0.2.0"

# messages go to loggers under "openmm_granular"; the program that imports us shows them
logging.getLogger(__name__).addHandler(logging.NullHandler())

from .engine import EXPORTS as _ENGINE  # noqa: E402  (a table of names: imports nothing)

__all__ = list(_ENGINE)

__citation__ = """N. Upadhyaya, L. R. Gómez, V. Vitelli, "Soliton attenuation and emergent
hydrodynamics in fragile matter", Phys. Rev. X 4, 011045 (2014), doi:10.1103/PhysRevX.4.011045,
arXiv:1304.6692; and this package: see CITATION.cff."""

_SUBPACKAGES = ("engine", "analysis", "workflow", "paper")


def __getattr__(name):
    if name in _ENGINE:  # loaded on first use: `import openmm_granular` starts no OpenMM
        value = getattr(importlib.import_module(".engine", __name__), name)
    elif name in _SUBPACKAGES or name == "cli":
        value = importlib.import_module(f".{name}", __name__)
    else:
        raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
    globals()[name] = value
    return value


def __dir__():
    return sorted(set(globals()) | set(__all__) | set(_SUBPACKAGES))
