"""Reports read from the plugin's arrays between steps, without an OpenMM State.

A reporter's State costs more than the reduction it feeds: OpenMM copies positions,
velocities and forces out of the context, wraps them, and the package then makes the
velocities synchronous and, for the bins and the thermo stream, searches the contacts
again.  Where the plugin's integrator runs on the Reference platform with the plugin's
Hertz force as the System's only force, ``granularReadReport`` (``cpp/VerletIntegrator.cpp``)
does all of it in one pass over the platform's arrays: planar positions, synchronous
velocities v(t) = v(t - dt/2) + (dt/2) f(t)/m, the kinetic sums, momentum and bounds of
:class:`~openmm_granular.engine.fastpath.GrainSums`, and, when asked, the contact sums of
:class:`~openmm_granular.engine.fastpath.PairSums` (``cpp/ContactPass.cpp``, in SIMD lanes)
over the list of the force evaluation that gives f(t) (the leapfrog's, which the next step
then reuses; velocity Verlet's forces of the instant are at hand after a step, and are not
evaluated again); ``granularReadCurrents``
the Fourier current densities of :class:`~.reporters.CurrentDensityReporter` from the same
arrays, without copying them out; ``granularSampleCurrents`` and ``granularTakeCurrents``
have the integrator take those currents inside its steps, where f(t) is at hand, and hand
them over a block at a time (the reporter's ``block``).

:func:`openmm_granular.engine.simulation.read_state` takes this path for a State that
carries no positions (what the package's reporters ask OpenMM for where it applies) and
the State's path otherwise; both give the same numbers to round-off (the tests compare
every stream of the reporters).  ``$GRANULAR_HOST_REPORTS=0`` (or :data:`ENABLED` set to
False) turns it off.

Reduced units throughout: σ, m, K, τ.
"""

from __future__ import annotations

import ctypes
import functools
import os

import numpy as np

from .fastpath import GrainSums, PairSums
from .observables import is_harmonic

__all__ = ["ENABLED", "HostRead", "HostReader", "host_reader"]

#: Whether reports are read from the plugin's arrays where they can be
#: (``$GRANULAR_HOST_REPORTS=0``: always through an OpenMM State).
ENABLED = os.environ.get("GRANULAR_HOST_REPORTS", "1") != "0"

#: The numbers of a read (``REPORT_VALUES`` in ``cpp/VerletIntegrator.h``): time, step,
#: box x, y, kinetic, potential, max |z|, contacts, overlap, contact stress (4), kinetic
#: sums (4), momentum (2), smallest x, y, largest x, y.
_VALUES = 23
_ERROR = 512


class HostRead:
    """One instant read from the context's arrays (reduced units: σ, m, K, τ).

    Attributes
    ----------
    time : float
        In τ.
    step : int
        Integration steps since the context's start.
    box : ndarray, shape (2,)
        The context's box lengths in the plane, in σ.
    positions, velocities : ndarray, shape (n, 2)
        Unwrapped positions (σ) and synchronous velocities (σ/τ).
    forces : ndarray, shape (n, 2)
        f(t), in K/σ (NaN where none was at hand: velocity Verlet without contacts).
    kinetic_energy, potential_energy : float
        In K (the potential energy that of the forces read: NaN where they are).
    max_abs_z : float
        Largest |z| or |v_z| (σ, σ/τ).
    sums : PairSums or None
        The contact sums, when asked for.
    grains : GrainSums
        The kinetic sums, momentum and bounds of the grains.

    Examples
    --------
    >>> import openmm_granular as g
    >>> simulation = g.make_simulation(g.hexagonal(10, 4), dt=0.01, platform="Reference")
    >>> reader = host_reader(simulation)
    >>> read = reader.read(contacts=True) if reader else None
    >>> read is None or (read.step, read.positions.shape, read.sums.stress_sum.shape) == (
    ...     0, (40, 2), (2, 2))
    True
    """

    __slots__ = ("time", "step", "box", "positions", "velocities", "forces",
                 "kinetic_energy", "potential_energy", "max_abs_z", "sums", "grains")

    def __init__(self, positions, velocities, forces, energy, values, contacts):
        self.time = float(values[0])
        self.step = int(values[1])
        self.box = values[2:4]  # views of the read's own array of values
        self.positions, self.velocities, self.forces = positions, velocities, forces
        self.kinetic_energy = float(values[4])
        self.potential_energy = float(values[5])
        self.max_abs_z = float(values[6])
        self.sums = PairSums(energy, values[9:13].reshape(2, 2), int(values[7]),
                             float(values[8])) if contacts else None
        self.grains = GrainSums(values[13:17].reshape(2, 2), values[17:19], values[19:21],
                                values[21:23])


class HostReader:
    """The host read of one simulation's integrator (see :func:`host_reader`).

    Parameters
    ----------
    function, currents, sample, take : ctypes function
        ``granularReadReport``, ``granularReadCurrents``, ``granularSampleCurrents`` and
        ``granularTakeCurrents`` of the loaded plugin.
    integrator : openmm.Integrator
        The plugin's Verlet integrator, bound to its context.
    n : int
        Number of particles.

    Examples
    --------
    A read at rest: a lattice whose grains just touch (round-off overlaps of ~1e-16 σ):

    >>> import openmm_granular as g
    >>> simulation = g.make_simulation(g.hexagonal(10, 4), dt=0.01, platform="Reference")
    >>> reader = host_reader(simulation)
    >>> read = reader.read(contacts=True) if reader else None
    >>> read is None or bool(read.kinetic_energy < 1e-30 and read.potential_energy < 1e-30)
    True
    """

    def __init__(self, function, currents, integrator, n, sample, take):
        self._function = function
        self._currents = currents
        self._sample, self._take = sample, take
        self._integrator = integrator  # keeps the C++ object alive as long as we point at it
        self._address = int(integrator.this)
        self.n = n
        self._error = ctypes.create_string_buffer(_ERROR)
        self._harmonic = {}  # k.tobytes(): is_harmonic(k)
        self._sampled = None  # (n_k, capacity) of the active sampler

    def read(self, contacts=False) -> HostRead:
        """Read the current instant; with ``contacts``, also the contact sums (over the
        forces the context holds at these positions, else over one force evaluation, which
        the integrator's next step reuses).

        Raises
        ------
        RuntimeError
            The plugin refused (the context changed under it); the message says why.
        """
        n = self.n
        positions, velocities, forces = np.empty((n, 2)), np.empty((n, 2)), np.empty((n, 2))
        energy = np.empty(n) if contacts else None
        values = np.empty(_VALUES)
        code = self._function(self._address, int(bool(contacts)), positions.ctypes.data,
                              velocities.ctypes.data, forces.ctypes.data,
                              energy.ctypes.data if contacts else None, values.ctypes.data,
                              self._error, _ERROR)
        if code:
            raise RuntimeError(f"the plugin's report read failed: {self._error.value.decode()}")
        return HostRead(positions, velocities, forces, energy, values, contacts)

    def harmonic(self, k):
        """Whether wavenumbers are k_n = n k_1 (:func:`.observables.is_harmonic`, the rule
        of :meth:`currents`), remembered for each k asked: a reporter asks the same k at
        every report.  ``k``: ndarray of float, in 1/σ."""
        key = k.tobytes()
        known = self._harmonic.get(key)
        if known is None:
            known = self._harmonic[key] = is_harmonic(k)
        return known

    def currents(self, k1, n_k):
        """The current densities j_α(k_n) = N^{-1/2} Σ_i v_iα e^{i k_n x_i}, k_n = n k1
        (n = 1 … n_k), at the current instant, computed in the plugin from the context's
        arrays (as :func:`.observables.current_densities` computes them: e^{i k1 x} by
        quarter turns and a series, and the recurrence over n).  Reduced units: k1 in 1/σ.  Returns
        ``(step, time, j)`` as :func:`.simulation.read_currents` does.
        """
        out = np.empty(4 * n_k + 2)
        if self._currents(self._address, float(k1), int(n_k), out.ctypes.data, self._error,
                          _ERROR):
            raise RuntimeError(f"the plugin's currents failed: {self._error.value.decode()}")
        j = out[:4 * n_k].view(np.complex128).reshape(n_k, 2)
        return int(out[-1]), float(out[-2]), j


    def sample_currents(self, k1, n_k, interval, capacity):
        """Have the integrator take the currents of :meth:`currents` inside its steps, at
        every step that is a multiple of ``interval`` after the current one, where the
        forces of that instant are at hand (no evaluation of their own, no State, no
        Python), keeping up to ``capacity`` rows for :meth:`take_currents`.  Reduced units:
        k1 in 1/σ.

        Returns
        -------
        bool
            False where the integrator refused (another sampler is active).
        """
        code = self._sample(self._address, float(k1), int(n_k), int(interval), int(capacity),
                            self._error, _ERROR)
        if code:
            return False
        self._sampled = (int(n_k), int(capacity))
        return True

    def take_currents(self, current=True):
        """The rows sampled since the last take, oldest first, and with ``current`` the
        current instant's if it is a sampled step without a row yet (read as
        :meth:`currents` reads it).  Returns ``(steps, times, j)``: int and float arrays of
        the rows' steps and times (τ), and j, complex, shape (rows, n_k, 2), in σ/τ.

        Raises
        ------
        RuntimeError
            No sampler is active, or it had to leave rows out (nobody took them for longer
            than its capacity).
        """
        n_k, capacity = self._sampled
        width = 4 * n_k + 2
        out = np.empty((capacity + 1, width))
        rows = self._take(self._address, int(bool(current)), out.ctypes.data, capacity + 1,
                          self._error, _ERROR)
        if rows < 0:
            raise RuntimeError(f"the plugin's sampled currents failed: "
                               f"{self._error.value.decode()}")
        out = out[:rows]
        j = np.ascontiguousarray(out[:, :4 * n_k]).view(np.complex128).reshape(rows, n_k, 2)
        return out[:, -1].astype(np.int64), out[:, -2].copy(), j


def host_reader(simulation):
    """The host read of a simulation's reports, or None where it does not apply.

    It applies where :data:`ENABLED`, the plugin is loaded, the integrator is the plugin's
    Verlet (:func:`~openmm_granular.engine.plugin.verlet_integrator`) on the Reference
    platform and the System's only force is the plugin's Hertz force.

    Parameters
    ----------
    simulation : openmm.app.Simulation

    Returns
    -------
    HostReader or None

    Examples
    --------
    >>> import openmm_granular as g
    >>> from openmm_granular.engine import plugin
    >>> simulation = g.make_simulation(g.hexagonal(10, 4), dt=0.01, platform="Reference")
    >>> reader = host_reader(simulation)
    >>> reader is None or reader.read().positions.shape == (40, 2)
    True
    >>> host_reader(g.make_simulation(g.hexagonal(10, 4), dt=0.01, platform="Reference",
    ...                               contact_force="custom")) is None
    True
    """
    from . import plugin

    if not ENABLED or not plugin.is_native_verlet(simulation.integrator):
        return None
    available, function, currents, sample, take = _bindings(str(plugin.load()))
    error = ctypes.create_string_buffer(_ERROR)
    if available(int(simulation.integrator.this), error, _ERROR):
        return None
    return HostReader(function, currents, simulation.integrator,
                      simulation.system.getNumParticles(), sample, take)


@functools.cache
def _bindings(library_path):
    """The plugin's report entry points, typed (once per library)."""
    library = ctypes.CDLL(library_path)
    text = [ctypes.c_char_p, ctypes.c_int]
    available = library.granularReportUnavailable
    available.argtypes = [ctypes.c_void_p] + text
    function = library.granularReadReport
    function.argtypes = [ctypes.c_void_p, ctypes.c_int] + [ctypes.c_void_p] * 5 + text
    currents = library.granularReadCurrents
    currents.argtypes = [ctypes.c_void_p, ctypes.c_double, ctypes.c_int, ctypes.c_void_p] + text
    sample = library.granularSampleCurrents
    sample.argtypes = [ctypes.c_void_p, ctypes.c_double] + [ctypes.c_int] * 3 + text
    take = library.granularTakeCurrents
    take.argtypes = [ctypes.c_void_p, ctypes.c_int, ctypes.c_void_p, ctypes.c_int] + text
    for entry in (available, function, currents, sample, take):
        entry.restype = ctypes.c_int
    return available, function, currents, sample, take
