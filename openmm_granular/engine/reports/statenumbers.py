"""The numbers of an OpenMM State, without the unit wrapper's copies.

``State.getPositions(asNumpy=True)`` and ``Quantity.value_in_unit`` copy and look up
more than a report needs (~50 µs a vector at N = 4000, ~50 µs for a box); these read the
same numbers directly.  OpenMM's units are σ, σ/τ, K/σ, K and τ here (reduced units).
"""

import numpy as np
import openmm
from openmm import unit

__all__ = ["vectors", "number", "potential_energy"]

#: OpenMM's units of a State's vectors, which are σ, σ/τ and K/σ here.
UNITS = {"Positions": unit.nanometer, "Velocities": unit.nanometer / unit.picosecond,
         "Forces": unit.kilojoule_per_mole / unit.nanometer}

#: Whether this OpenMM has the State's private copy into an array (the public call else).
RAW_VECTORS = hasattr(openmm.State, "_getVectorAsNumpy")


def vectors(state, kind, n):
    """A State's positions, velocities or forces as an (n, 3) array of numbers.

    Copied straight from the State by the call ``State.getPositions(asNumpy=True)`` makes
    itself (``_getVectorAsNumpy``), without the unit wrapper's copies and ``dir()``
    lookups; the public call where an OpenMM lacks it.  In reduced units (OpenMM's nm, ps
    and kJ/mol are σ, τ and K here).

    Parameters
    ----------
    state : openmm.State
    kind : {"Positions", "Velocities", "Forces"}
    n : int
        Number of particles (count).

    Returns
    -------
    ndarray, shape (n, 3)
        In σ, σ/τ or K/σ.

    Examples
    --------
    >>> import openmm_granular as g
    >>> simulation = g.make_simulation(g.hexagonal(10, 4), dt=0.01, platform="Reference")
    >>> state = simulation.context.getState(getPositions=True)
    >>> vectors(state, "Positions", 40).shape
    (40, 3)
    """
    if RAW_VECTORS:
        out = np.empty((n, 3))
        state._getVectorAsNumpy(getattr(openmm.State, kind), out)
        return out
    return getattr(state, f"get{kind}")(asNumpy=True).value_in_unit(UNITS[kind])


def number(quantity, in_unit):
    """The number(s) of a Quantity in ``in_unit``: its value as it is when already in that
    unit (``value_in_unit`` deep-copies even then), else converted.

    Examples
    --------
    >>> from openmm import unit
    >>> number(2.0 * unit.picosecond, unit.picosecond)
    2.0
    >>> number(1.0 * unit.nanosecond, unit.picosecond)
    1000.0
    """
    return quantity._value if quantity.unit == in_unit else quantity.value_in_unit(in_unit)


def potential_energy(state):
    """A State's potential energy in K, or NaN for a State fetched without energy.

    Examples
    --------
    >>> import openmm_granular as g
    >>> simulation = g.make_simulation(g.hexagonal(10, 4), dt=0.01, platform="Reference")
    >>> potential_energy(simulation.context.getState())  # no energy asked for
    nan
    """
    try:
        return number(state.getPotentialEnergy(), unit.kilojoule_per_mole)
    except openmm.OpenMMException:
        return float("nan")
