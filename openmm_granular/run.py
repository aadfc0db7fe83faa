"""The paper's basic experiment: an impulse into a packing, integrated by OpenMM.

Reduced units throughout: σ, m, K, τ = σ (m/K)^{1/2}.
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass, field
from pathlib import Path

import h5py

import numpy as np
from tqdm.auto import tqdm

from .fluid import remove_drift as _remove_drift
from .forces import HERTZ_ALPHA
from .impulse import DEFAULT_IMPACT_SPEED, Bins, impulse_velocities
from .integrators import check_timestep, default_timestep
from .reporters import (BinnedVelocityReporter, CheckpointReporter, CurrentDensityReporter,
                        ThermoReporter, TrajectoryReporter)
from .runfile import FLUSH_SECONDS, MemoryWriter, RunWriter, load_run
from .simulation import make_simulation, read_state, set_velocities
from .plugin import resolve
from .system import DEFAULT_PLATFORM, get_platform, platform_name, platform_precision
from .theory import nesterenko_speed

__all__ = ["run_impulse", "resume_run", "ImpulseRun", "crossing_time", "checkpoint_path"]

#: Default number of reports over a run.
DEFAULT_REPORTS = 200


@dataclass
class ImpulseRun:
    """What :func:`run_impulse` returns.

    Attributes
    ----------
    packing : Packing
    parameters : dict
        Every run parameter (``dt`` in τ, ``impact_speed`` in σ/τ, ...).
    streams : dict
        ``{"bins": {...}, "thermo": {...}, "currents": {...}}`` as numpy arrays (see the
        reporters; ``currents`` only when asked for).
    path : str or None
        The run file, if one was written.
    wall_seconds : float
    final : dict
        ``positions`` (σ), ``velocities`` (σ/τ, synchronous), ``time`` (τ), ``step`` of
        the last step (float64; also in the run file's ``/final`` group): where a
        follow-up experiment, e.g. a step strain, starts.
    """

    packing: object
    parameters: dict
    streams: dict
    path: str | None = None
    wall_seconds: float = 0.0
    bins: Bins | None = field(default=None, repr=False)
    final: dict | None = field(default=None, repr=False)

    @property
    def max_overlap(self) -> float:
        """Largest δ/σ seen at any report."""
        return float(np.max(self.streams["thermo"]["max_overlap"]))

    @property
    def energy_drift(self) -> float:
        """Largest |E(t) - E(0)| / |E(0)| over the reports."""
        return float(np.max(np.abs(self.streams["thermo"]["drift"])))

    def summary(self) -> str:
        """One line: size, time, energy drift, largest overlap, speed."""
        p = self.parameters
        return (f"N={self.packing.n} U_p={p['impact_speed']:g} dt={p['dt']:.4g} "
                f"steps={p['steps']} t={p['steps'] * p['dt']:.4g} platform={p['platform']}"
                f"/{p['precision']} force={p.get('contact_force', 'custom')} "
                f"|dE/E|max={self.energy_drift:.2e} "
                f"max δ/σ={self.max_overlap:.3g} wall={self.wall_seconds:.1f}s"
                + (f" -> {self.path}" if self.path else ""))


def crossing_time(packing, impact_speed):
    """Rough time for the solitary wave to cross the packing, in τ.

    The packing's x extent divided by Nesterenko's chain speed for v_m = U_p (an
    estimate only: the lattice wave's speed and amplitude differ by factors of order 1).
    """
    span = float(np.ptp(packing.positions[:, 0])) + 1.0
    return span / float(nesterenko_speed(impact_speed))


def complete_run(path, packing, **parameters):
    """A run file to reuse: complete, of this packing, made with these parameters; else None.

    Parameters
    ----------
    path : str or Path
        The run file (absent, unreadable or incomplete: None).
    packing : Packing
        Must equal the stored one (positions, radii, masses).
    **parameters
        Run parameters (as :func:`run_impulse` records them) that must match; floats to
        a relative 1e-12.

    Returns
    -------
    dict or None
        :func:`~openmm_granular.runfile.load_run` of the file.
    """
    path = Path(path)
    if not path.exists():
        return None
    try:
        data = load_run(path)
    except (OSError, ValueError, KeyError):
        return None
    stored, q = data["packing"], data["parameters"]
    if not (data["attrs"].get("complete") and stored.n == packing.n
            and all(np.array_equal(getattr(stored, a), getattr(packing, a))
                    for a in ("positions", "radii", "masses"))):
        return None
    for key, value in parameters.items():
        have = q.get(key)
        if isinstance(value, float) and isinstance(have, (int, float)):
            if not np.isclose(have, value, rtol=1e-12, atol=0):
                return None
        elif have != value:
            return None
    return data


def checkpoint_path(output):
    """The checkpoint file beside a run file: ``<output>.chk``."""
    output = Path(output)
    return output.with_name(output.name + ".chk")


def _positive_int(name, value):
    if value is None:
        return None
    if int(value) != value or value < 1:
        raise ValueError(f"{name}={value!r} must be an integer >= 1 (steps)")
    return int(value)


def run_impulse(packing, impact_speed=DEFAULT_IMPACT_SPEED, *, duration=None, steps=None,
                dt=None, platform=DEFAULT_PLATFORM, precision=None, threads=None, integrator="verlet",
                bin_width=1.0, bins=None, interval=None, thermo_interval=None,
                n_max=None, current_interval=None, checkpoint_interval=None,
                trajectory=None, trajectory_interval=None, output=None, overwrite=False,
                flush_seconds=FLUSH_SECONDS, progress=False, K=1.0, alpha=HERTZ_ALPHA,
                max_overlap=0.1, remove_drift=False, contact_force=None):
    """Hit the leftmost bin of a packing at speed U_p and integrate, streaming the results.

    Parameters
    ----------
    packing : Packing
    impact_speed : float
        U_p, in σ/τ (default 0.01: small strain, see :mod:`openmm_granular.impulse`).
    duration : float, optional
        Simulated time, in τ.  Default: 0.8 × :func:`crossing_time`.  Ignored if
        ``steps`` is given.
    steps : int, optional
        Number of time steps.
    dt : float, optional
        Time step, in τ; default :func:`~openmm_granular.integrators.default_timestep`
        (t_c/300 for the lightest pair at U_p).  Refused beyond t_c/10.
    platform, precision, threads
        See :func:`openmm_granular.system.get_platform`; ``"auto"`` (the default) is
        resolved by :func:`openmm_granular.system.platform_name` and the platform used is
        recorded.
    integrator : {"verlet", "velocity-verlet"}
        See :func:`openmm_granular.simulation.make_simulation`.
    bin_width : float
        Bin width along x, in σ (bins start at the leftmost grain).
    bins : Bins, optional
        Explicit bins (overrides ``bin_width``).
    interval : int, optional
        Steps between bin-profile reports (default: about 200 reports per run).
    thermo_interval : int, optional
        Steps between thermodynamic reports (default ``interval``).
    n_max : int, optional
        Stream the current densities j(k) for k = 2πn/L_x, n = 1 … n_max (default: off).
    current_interval : int, optional
        Steps between current-density reports (default ``interval``).
    checkpoint_interval : int, optional
        Steps between OpenMM checkpoints beside ``output`` (:func:`checkpoint_path`);
        default: ten per run when ``output`` is given.  :func:`resume_run` continues from
        the last one.
    trajectory : str or Path, optional
        Also write the full trajectory (synchronous velocities) in mdtraj's HDF5 format.
    trajectory_interval : int, optional
        Steps between trajectory frames (default ``interval``).
    output : str or Path, optional
        Run file to write (see ``docs/run-format.md``).
    overwrite : bool
        Allow replacing ``output``.
    flush_seconds : float
        Longest wall-clock time between flushes of the run file.
    progress : bool
        Show a tqdm progress bar (quiet when stderr is not a terminal).
    K, alpha, max_overlap
        Contact law and accepted initial overlap.
    remove_drift : bool
        Boost the initial velocities to the centre-of-mass frame (periodic x only): the
        impulse's net momentum then does not drift the whole packing
        (:func:`openmm_granular.fluid.remove_drift`).
    contact_force : {"auto", "custom", "plugin"}, optional
        The Hertz force's implementation (:func:`openmm_granular.plugin.resolve`); the one
        used is recorded in the run's parameters.

    Returns
    -------
    ImpulseRun
    """
    # everything is validated before the first step and before any file is created
    bins = bins or Bins.covering(packing, bin_width)
    v0 = impulse_velocities(packing, impact_speed, bins=bins)
    if remove_drift:
        if not packing.periodic[0]:
            raise ValueError("remove_drift=True needs a packing periodic in x: with an open "
                             "end the impulse's momentum is carried off, not a drift")
        v0 = _remove_drift(v0, packing.masses)
    dt = default_timestep(impact_speed, packing.masses, K=K, alpha=alpha) if dt is None else dt
    check_timestep(dt, impact_speed, packing.masses, K=K, alpha=alpha)
    if steps is None:
        duration = 0.8 * crossing_time(packing, impact_speed) if duration is None else duration
        if not (np.isfinite(duration) and duration > 0):
            raise ValueError(f"duration={duration!r} must be a finite time > 0 (in τ)")
        steps = int(np.ceil(duration / dt))
    steps = _positive_int("steps", steps)
    interval = _positive_int("interval", max(1, steps // DEFAULT_REPORTS) if interval is None
                             else interval)
    if output is None and checkpoint_interval is not None:
        raise ValueError("checkpoint_interval needs an output run file")
    if checkpoint_interval is None and output is not None:
        checkpoint_interval = max(1, steps // 10)
    platform = platform_name(platform)
    _, properties = get_platform(platform, precision=precision, threads=threads)
    contact_force = resolve(contact_force, platform)
    parameters = dict(
        impact_speed=float(impact_speed), dt=float(dt), steps=steps, interval=interval,
        thermo_interval=_positive_int("thermo_interval", thermo_interval or interval),
        n_max=_positive_int("n_max", n_max),
        current_interval=_positive_int("current_interval", current_interval or interval),
        checkpoint_interval=_positive_int("checkpoint_interval", checkpoint_interval),
        trajectory=None if trajectory is None else str(trajectory),
        trajectory_interval=_positive_int("trajectory_interval", trajectory_interval or interval),
        platform=platform, precision=platform_precision(platform, properties), threads=threads,
        integrator=integrator, K=float(K), alpha=float(alpha), max_overlap=float(max_overlap),
        remove_drift=bool(remove_drift), contact_force=contact_force,
        bin_width=float(bins.width), bin_origin=float(bins.origin), bin_count=int(bins.count),
        flush_seconds=float(flush_seconds))
    simulation = make_simulation(packing, dt=dt, platform=platform, precision=precision,
                                 threads=threads, integrator=integrator, K=K, alpha=alpha,
                                 max_overlap=max_overlap, contact_force=contact_force)
    set_velocities(simulation, v0)
    if output is not None and Path(output).exists() and not overwrite:
        raise FileExistsError(f"{output} exists; pass overwrite=True to replace it, or "
                              f"resume_run() it")
    reporters = _Reporters(packing, parameters, output, bins)  # validates n_max, bins
    writer = (MemoryWriter() if output is None else
              RunWriter(output, packing, overwrite=overwrite, flush_seconds=flush_seconds))
    writer.write_parameters(parameters, _UNITS)
    return _execute(simulation, writer, reporters, packing, parameters, progress,
                    first_report=True)


_UNITS = dict(impact_speed="sigma/tau", dt="tau", K="K", bin_width="sigma",
              bin_origin="sigma", interval="steps", thermo_interval="steps",
              current_interval="steps", checkpoint_interval="steps",
              trajectory_interval="steps", flush_seconds="s (wall clock)")


class _Reporters:
    """The reporters of a run, built from its parameters (the same for a resume)."""

    def __init__(self, packing, parameters, output, bins):
        p = parameters
        self.bins = bins
        self.p, self.packing, self.output = p, packing, output
        if p["n_max"] is not None:  # validate before any file exists
            CurrentDensityReporter(None, p["current_interval"], packing.box[0], p["n_max"],
                                   bin_width=p["bin_width"])

    def build(self, writer, *, trajectory=True):
        p, packing = self.p, self.packing
        self.thermo = ThermoReporter(writer, p["thermo_interval"], packing)
        data = [BinnedVelocityReporter(writer, p["interval"], self.bins), self.thermo]
        if p["n_max"] is not None:
            data.append(CurrentDensityReporter(writer, p["current_interval"], packing.box[0],
                                               p["n_max"], bin_width=p["bin_width"]))
        extra = []
        if trajectory and p["trajectory"] is not None:
            extra.append(TrajectoryReporter(p["trajectory"], p["trajectory_interval"]))
        if p["checkpoint_interval"] is not None:
            extra.append(CheckpointReporter(checkpoint_path(self.output),
                                            p["checkpoint_interval"], writer))
        self.all = data + extra  # checkpoints last: after the rows of their step
        return data


def _execute(simulation, writer, reporters, packing, parameters, progress, *,
             first_report, restore=None):
    steps = parameters["steps"]
    dt = parameters["dt"]
    try:
        data = reporters.build(writer, trajectory=first_report)
        if first_report:  # a resumed file has its streams already
            for reporter in data:
                reporter.declare()
        if restore is not None:
            reporters.thermo.restore(restore)
        writer.start()
        simulation.reporters += reporters.all
        start = _time.perf_counter()
        if first_report:  # the initial state, at step 0
            state = simulation.context.getState(getPositions=True, getVelocities=True,
                                                getForces=True, getEnergy=True)
            for reporter in data:
                reporter.report(simulation, state)
        chunk = min(r.interval for r in reporters.all)
        thermo = reporters.thermo
        # disable=None: tqdm stays quiet when stderr is not a terminal (logs, CI)
        with tqdm(total=steps, initial=simulation.currentStep, unit="step",
                  disable=None if progress else True, desc="impulse") as bar:
            while simulation.currentStep < steps:
                n = min(chunk, steps - simulation.currentStep)
                simulation.step(n)
                bar.update(n)
                bar.set_postfix(t=f"{simulation.currentStep * dt:.4g}",
                                dE=f"{thermo.last_drift:.1e}",
                                overlap=f"{thermo.max_overlap:.3g}")
        wall = _time.perf_counter() - start
        snap = read_state(simulation)
        final = dict(positions=snap.positions, velocities=snap.velocities,
                     time=float(snap.time), step=int(simulation.currentStep))
    finally:
        writer.close()
        for reporter in getattr(reporters, "all", []):
            if isinstance(reporter, TrajectoryReporter):
                reporter.close()
    output = reporters.output
    if output is None:
        streams = writer.arrays()
    else:
        with h5py.File(output, "r+") as f:  # closed cleanly: the last state, then complete
            group = f.require_group("final")
            for name in ("positions", "velocities"):
                if name in group:
                    del group[name]
                group.create_dataset(name, data=final[name])
                group[name].attrs["units"] = "sigma" if name == "positions" else "sigma/tau"
            group.attrs["time"], group.attrs["step"] = final["time"], final["step"]
            f.attrs["complete"] = True
        checkpoint_path(output).unlink(missing_ok=True)
        run = load_run(output)
        streams = {k: v for k, v in run.items() if k not in ("packing", "parameters", "attrs")}
    streams.pop("final", None)
    return ImpulseRun(packing, parameters, streams, None if output is None else str(output),
                      wall, reporters.bins, final)


def resume_run(path, *, progress=False):
    """Continue an interrupted run file from its last checkpoint, to its planned end.

    The run is rebuilt from the parameters and packing stored in the file, on the same
    platform; the checkpoint restores positions, velocities and step exactly, every row
    written after the checkpoint is dropped and recomputed, and the file is continued in
    place.  On the Reference platform the result equals an uninterrupted run.

    Parameters
    ----------
    path : str or Path
        A run file written by :func:`run_impulse` with checkpoints.
    progress : bool
        Show a tqdm progress bar.

    Returns
    -------
    ImpulseRun
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"run file {path} does not exist")
    run = load_run(path)
    if run["attrs"].get("complete"):
        raise ValueError(f"{path} is a complete run; nothing to resume")
    chk = checkpoint_path(path)
    if not chk.exists():
        raise FileNotFoundError(f"{path} has no checkpoint {chk}; it cannot be resumed")
    p = dict(run["parameters"])
    p = {k: v for k, v in p.items() if not k.endswith("_units")}
    if p.get("trajectory") is not None:
        raise ValueError("resume does not continue the mdtraj trajectory of a run; start "
                         "the run again, or run it without a trajectory")
    packing = run["packing"]
    simulation = make_simulation(packing, dt=p["dt"], platform=p["platform"],
                                 precision=None if p["platform"] in ("CPU", "Reference")
                                 else p["precision"], threads=p["threads"],
                                 integrator=p["integrator"], K=p["K"], alpha=p["alpha"],
                                 max_overlap=p["max_overlap"],
                                 contact_force=p.get("contact_force", "custom"))
    simulation.loadCheckpoint(str(chk))
    step = int(simulation.context.getState().getStepCount())
    simulation.currentStep = step
    keep = {name: int(np.count_nonzero(run[name]["step"] <= step))
            for name in ("bins", "thermo", "currents") if name in run}
    writer = RunWriter.reopen(path, keep, flush_seconds=p["flush_seconds"])
    bins = Bins(p["bin_origin"], p["bin_width"], p["bin_count"])
    thermo_rows = {k: v[:keep["thermo"]] for k, v in run["thermo"].items()}
    return _execute(simulation, writer, _Reporters(packing, p, path, bins), packing, p,
                    progress, first_report=False, restore=thermo_rows)
