"""The OpenMM reporter protocol as the package's reporters share it: a row every
``interval`` steps, or, where the plugin's integrator takes the rows inside its steps, a
block of rows every ``block`` steps.

OpenMM asks each reporter when its next report is due (``describeNextReport``) and calls
``report(simulation, state)`` then.  A :class:`Periodic` reporter asks for one every
``interval`` steps and writes one row from the State (or the host read of
:mod:`~openmm_granular.engine.reports.native_reads`).  Given a ``block`` and where the host read
applies, it instead starts a :class:`~openmm_granular.engine.reports.native_reads.Sampler` (the rows
taken at the same steps, with the same arithmetic, to the bit), asks OpenMM for a report
every ``block`` steps only, and writes the rows taken since the last one at once: no
State, no force evaluation and no Python per row.  :func:`drain` writes the rows held back
(before a checkpoint, when a run stops or ends).

Reduced units throughout: σ, m, K, τ.
"""

from __future__ import annotations

import numpy as np

from .native_reads import host_reader
from .state import needs_forces, reads_host

__all__ = ["Periodic", "check_block", "check_interval", "chunk_steps", "drain", "next_report"]

#: What a report reads of a State: everything.
INCLUDE = ["positions", "velocities", "forces", "energy"]


def next_report(simulation, interval, include, periodic=False):
    """The dict form of ``describeNextReport`` for a report every ``interval`` steps.

    The forces are left out where the integrator's velocities need none (velocity Verlet),
    and everything where the reports are read from the context's arrays
    (:func:`.simulation.reads_host`).  Positions are asked for unwrapped
    (``periodic=False``): OpenMM's wrapping into the box costs a State ~100 µs at N = 4000,
    and no report needs it (contacts take the minimum image, e^{ikx} has the box's period,
    the bins fold x themselves).

    Parameters
    ----------
    simulation : openmm.app.Simulation
    interval : int
        Steps between reports.
    include : list of str
        What a State of the report holds, in OpenMM's names.
    periodic : bool
        Whether its positions are wrapped into the box.

    Returns
    -------
    dict
        ``steps`` (to the next report), ``periodic``, ``include``.

    Examples
    --------
    >>> import openmm_granular as g
    >>> simulation = g.make_simulation(g.hexagonal(10, 4), dt=0.01, platform="Reference")
    >>> simulation.step(3)
    >>> next_report(simulation, 10, INCLUDE)["steps"]
    7
    """
    if reads_host(simulation):
        include = []
    elif not needs_forces(simulation):
        include = [name for name in include if name != "forces"]
    return {"steps": interval - simulation.currentStep % interval, "periodic": periodic,
            "include": list(include)}


def check_interval(interval):
    """``interval`` as an int, or a ValueError naming it: a count of steps ≥ 1.

    Examples
    --------
    >>> check_interval(50.0)
    50
    """
    if int(interval) != interval or interval < 1:
        raise ValueError(f"interval={interval!r} must be an integer >= 1 (steps)")
    return int(interval)


def check_block(block, interval):
    """``block`` as an int (or None), or a ValueError naming it: a multiple of the
    ``interval`` (steps).

    Examples
    --------
    >>> check_block(1000, 50), check_block(None, 50)
    (1000, None)
    """
    if block is not None and (int(block) != block or block < 1 or block % interval):
        raise ValueError(f"block={block!r} must be a multiple of interval={interval} (steps)")
    return None if block is None else int(block)


def chunk_steps(interval, at_least):
    """The fewest steps, whole ``interval`` s of them, that make ``at_least`` steps (a run's
    progress chunk, and the block of its reporters).

    Parameters
    ----------
    interval, at_least : int
        Steps.

    Returns
    -------
    int
        Steps.

    Examples
    --------
    >>> chunk_steps(50, 1000), chunk_steps(300, 1000)
    (1000, 1200)
    """
    return interval * -(-at_least // interval)


class Periodic:
    """A reporter of one stream: a row every ``interval`` steps, or a block of rows taken
    inside the integrator's steps every ``block`` steps (see the module's docstring).

    A subclass names its ``stream`` and ``include`` and writes rows: :meth:`report_row`
    one from a State (or the host read), and, to take part in blocks, :meth:`start_sampler`
    starts its sampler and :meth:`write_rows` writes the rows the sampler took.

    Parameters
    ----------
    writer : RunWriter or MemoryWriter
    interval : int
        Steps between rows.
    block : int, optional
        Steps between the reports that write the rows taken inside the steps (a multiple
        of ``interval``), where the plugin's integrator takes them; None: each row at its
        step.

    Examples
    --------
    A stream of the step and time alone, every 5 steps, in blocks of 20:

    >>> import openmm_granular as g
    >>> from openmm_granular.engine.runfile.writer import MemoryWriter
    >>> class Clock(Periodic):
    ...     stream = "clock"
    ...     def report_row(self, simulation, state):
    ...         self.writer.append(self.stream, step=simulation.currentStep)
    >>> simulation = g.make_simulation(g.hexagonal(10, 4), dt=0.01, platform="Reference")
    >>> writer = MemoryWriter()
    >>> simulation.reporters.append(Clock(writer, 5, block=20))
    >>> simulation.step(12)
    >>> writer.arrays()["clock"]["step"].tolist()
    [5, 10]
    """

    stream = None
    include = INCLUDE

    def __init__(self, writer, interval, block=None):
        self.writer = writer
        self.interval = check_interval(interval)
        self.block = check_block(block, self.interval)
        # (simulation, Sampler) taking our rows, False where refused; the last row's step
        self._sampler, self._last_step = None, -1

    def describeNextReport(self, simulation):
        if self.block is not None and self._sampling(simulation):
            return next_report(simulation, self.block, self.include)
        return next_report(simulation, self.interval, self.include)

    def columns(self):
        """``{column: (row shape, dtype, units)}`` of this reporter's stream."""
        return {"step": ((), np.int64, "steps"), "time": ((), np.float64, "tau")}

    def declare(self):
        """Create this reporter's stream in its writer (before ``writer.start()``)."""
        self.writer.declare(self.stream, **self.columns())

    def report(self, simulation, state):
        """Write the rows held back, and this step's if it is ours and has none yet."""
        step = simulation.context.getStepCount() if state is None else state.getStepCount()
        if self._sampler and self._sampler[0] is simulation:
            sampler = self._sampler[1]
            here = reads_host(simulation) and step == simulation.context.getStepCount()
            rows = sampler.take(here)
            if len(rows):
                self._last_step = int(rows[-1, sampler.step_column])
                self.write_rows(simulation, rows)
        if step % self.interval == 0 and not (self._sampler and step <= self._last_step):
            self.report_row(simulation, state)

    def drain(self, simulation):
        """Write the rows held back, and the current instant's if it is one of ours."""
        if self._sampler and self._sampler[0] is simulation:
            self.report(simulation, None)

    def _sampling(self, simulation):
        """Whether the integrator takes our rows in its steps (from the first call on)."""
        if self._sampler is None and reads_host(simulation):
            reader = host_reader(simulation)  # asked once: a refusal stays one
            sampler = None if reader is None else self.start_sampler(
                simulation, reader, self.block // self.interval + 1)
            self._sampler = (simulation, sampler) if sampler is not None else False
        return bool(self._sampler) and self._sampler[0] is simulation and reads_host(simulation)

    def start_sampler(self, simulation, reader, capacity):
        """The :class:`~.native_reads.Sampler` of this stream's rows on ``reader``'s
        integrator (``capacity`` rows), or None (the default): each row at its step."""
        return None

    def report_row(self, simulation, state):
        """Write the row of the current instant, from ``state`` or the host read."""
        raise NotImplementedError

    def write_rows(self, simulation, rows):
        """Write the rows a sampler took (an array, one row each, oldest first)."""
        raise NotImplementedError


def drain(simulation):
    """Have a simulation's reporters write the rows they hold back (before a checkpoint,
    after a run's last step; see :class:`Periodic`'s ``block``).

    Parameters
    ----------
    simulation : openmm.app.Simulation

    Examples
    --------
    Bins every 10 steps in blocks of 100: after 50 steps they are held back until drained.

    >>> import openmm_granular as g
    >>> from openmm_granular.engine.runfile.writer import MemoryWriter
    >>> packing = g.hexagonal(10, 4)
    >>> simulation = g.make_simulation(packing, dt=0.01, platform="Reference")
    >>> writer = MemoryWriter()
    >>> bins = g.BinnedVelocityReporter(writer, 10, g.Bins.for_packing(packing), block=100)
    >>> bins.declare()
    >>> simulation.reporters.append(bins)
    >>> simulation.step(50)
    >>> drain(simulation)
    >>> writer.arrays()["bins"]["step"].tolist()
    [10, 20, 30, 40, 50]
    """
    for reporter in simulation.reporters:
        if hasattr(reporter, "drain"):
            reporter.drain(simulation)
