"""OpenMM reporters that stream granular observables into a run writer.

They follow OpenMM 8's reporter protocol (``describeNextReport`` returning the dict form,
``report(simulation, state)``), so they sit in ``Simulation.reporters`` next to OpenMM's
and mdtraj's own.  Each turns the State into a synchronous
:class:`~openmm_granular.simulation.Snapshot` and hands one row to its writer.

Reduced units throughout: σ, m, K, τ.
"""

from __future__ import annotations

import warnings

from .contacts import find_contacts
from .impulse import OVERLAP_WARNING
from .simulation import read_state

__all__ = ["BinnedVelocityReporter", "ThermoReporter", "DomainError"]

_INCLUDE = ["positions", "velocities", "forces", "energy"]


class DomainError(RuntimeError):
    """A grain left the open domain of its packing (its interactions would wrap)."""


class _Periodic:
    """Shared reporter plumbing: report every ``interval`` steps, and at step 0."""

    def __init__(self, writer, interval):
        if int(interval) != interval or interval < 1:
            raise ValueError(f"interval={interval!r} must be an integer >= 1 (steps)")
        self.writer = writer
        self.interval = int(interval)

    def describeNextReport(self, simulation):
        steps = self.interval - simulation.currentStep % self.interval
        return {"steps": steps, "periodic": None, "include": list(_INCLUDE)}


class BinnedVelocityReporter(_Periodic):
    """Bin-averaged velocity profile v(x, t) along the impact direction.

    Writes stream ``bins`` with columns ``step``, ``time`` (τ), ``count`` (grains per
    bin), ``vx``, ``vy`` (mean velocity per bin, σ/τ; NaN in empty bins).

    Parameters
    ----------
    writer : RunWriter or MemoryWriter
    interval : int
        Steps between reports.
    bins : Bins
        Lab-frame bins along x.
    """

    stream = "bins"

    def __init__(self, writer, interval, bins):
        super().__init__(writer, interval)
        self.bins = bins

    def report(self, simulation, state):
        snap = read_state(simulation, state)
        count, mean = self.bins.average(snap.positions[:, 0], snap.velocities)
        self.writer.append(self.stream, step=snap.step, time=snap.time, count=count,
                           vx=mean[:, 0], vy=mean[:, 1])


class ThermoReporter(_Periodic):
    """Energies, momentum, largest overlap and domain checks.

    Writes stream ``thermo`` with ``step``, ``time`` (τ), ``kinetic``, ``potential``,
    ``total`` (K), ``drift`` ((E - E_0)/|E_0|, dimensionless), ``momentum`` (m σ/τ,
    shape (2,)), ``max_overlap`` (largest δ/σ), ``max_abs_z`` (largest |z|, |v_z|; stays exactly 0).
    Warns once when the largest overlap exceeds δ/σ = 0.1, and raises
    :class:`DomainError` (after writing the row) when a grain leaves an open domain.

    Parameters
    ----------
    writer : RunWriter or MemoryWriter
    interval : int
        Steps between reports.
    packing : Packing
        Supplies radii, box and periodicity.
    """

    stream = "thermo"

    def __init__(self, writer, interval, packing):
        super().__init__(writer, interval)
        self.packing = packing
        self.initial_energy = None
        self.last_drift = 0.0
        self.max_overlap = 0.0
        self._warned = False

    def report(self, simulation, state):
        snap = read_state(simulation, state)
        p = self.packing
        overlap = find_contacts(snap.positions, p.radii, p.box, p.periodic).max_relative_overlap()
        self.max_overlap = max(self.max_overlap, overlap)
        energy = snap.total_energy
        if self.initial_energy is None:
            self.initial_energy = energy
        scale = abs(self.initial_energy) or 1.0
        self.last_drift = (energy - self.initial_energy) / scale
        self.writer.append(
            self.stream, step=snap.step, time=snap.time, kinetic=snap.kinetic_energy,
            potential=snap.potential_energy, total=energy,
            drift=self.last_drift,
            momentum=snap.momentum, max_overlap=overlap, max_abs_z=snap.max_abs_z,
        )
        if overlap > OVERLAP_WARNING and not self._warned:
            self._warned = True
            warnings.warn(
                f"largest overlap δ/σ = {overlap:.3g} at t = {snap.time:.4g} τ exceeds "
                f"{OVERLAP_WARNING}: outside the small-strain range of the Hertz law; use a "
                f"smaller impact speed", stacklevel=2)
        for axis, name in enumerate("xy"):
            if not p.periodic[axis]:
                coord = snap.positions[:, axis]
                if coord.min() < 0 or coord.max() > p.box[axis]:
                    raise DomainError(
                        f"a grain left the open {name} domain [0, {p.box[axis]:g}] σ at t = "
                        f"{snap.time:.4g} τ; give the packing more room or stop earlier")
