"""The paper's basic experiment: an impulse into a packing, integrated by OpenMM.

Reduced units throughout: σ, m, K, τ = σ (m/K)^{1/2}.
"""

from __future__ import annotations

import time as _time
from dataclasses import dataclass, field

import numpy as np
from tqdm.auto import tqdm

from .forces import HERTZ_ALPHA
from .impulse import DEFAULT_IMPACT_SPEED, Bins, impulse_velocities
from .integrators import check_timestep, default_timestep
from .reporters import BinnedVelocityReporter, ThermoReporter
from .runfile import MemoryWriter, RunWriter, load_run
from .simulation import make_simulation, set_velocities
from .system import get_platform, platform_precision
from .theory import nesterenko_speed

__all__ = ["run_impulse", "ImpulseRun", "crossing_time"]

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
        ``{"bins": {...}, "thermo": {...}}`` as numpy arrays (see the reporters).
    path : str or None
        The run file, if one was written.
    wall_seconds : float
    """

    packing: object
    parameters: dict
    streams: dict
    path: str | None = None
    wall_seconds: float = 0.0
    bins: Bins | None = field(default=None, repr=False)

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
                f"/{p['precision']} |dE/E|max={self.energy_drift:.2e} "
                f"max δ/σ={self.max_overlap:.3g} wall={self.wall_seconds:.1f}s"
                + (f" -> {self.path}" if self.path else ""))


def crossing_time(packing, impact_speed):
    """Rough time for the solitary wave to cross the packing, in τ.

    The packing's x extent divided by Nesterenko's chain speed for v_m = U_p (an
    estimate only: the lattice wave's speed and amplitude differ by factors of order 1).
    """
    span = float(np.ptp(packing.positions[:, 0])) + 1.0
    return span / float(nesterenko_speed(impact_speed))


def run_impulse(packing, impact_speed=DEFAULT_IMPACT_SPEED, *, duration=None, steps=None,
                dt=None, platform="CPU", precision=None, threads=None, integrator="verlet",
                bin_width=1.0, bins=None, interval=None, output=None, overwrite=False,
                progress=False, K=1.0, alpha=HERTZ_ALPHA, max_overlap=0.1):
    """Hit the leftmost bin of a packing at speed U_p and integrate.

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
        See :func:`openmm_granular.system.get_platform`.
    integrator : {"verlet", "velocity-verlet"}
        See :func:`openmm_granular.simulation.make_simulation`.
    bin_width : float
        Bin width along x, in σ (bins start at the leftmost grain).
    bins : Bins, optional
        Explicit bins (overrides ``bin_width``).
    interval : int, optional
        Steps between reports (default: about 200 reports per run).
    output : str or Path, optional
        Run file to write (streams flushed at every report).
    overwrite : bool
        Allow replacing ``output``.
    progress : bool
        Show a tqdm progress bar.
    K, alpha, max_overlap
        Contact law and accepted initial overlap.

    Returns
    -------
    ImpulseRun
    """
    # everything is validated before the first step
    bins = bins or Bins.covering(packing, bin_width)
    v0 = impulse_velocities(packing, impact_speed, bins=bins)
    dt = default_timestep(impact_speed, packing.masses, K=K, alpha=alpha) if dt is None else dt
    check_timestep(dt, impact_speed, packing.masses, K=K, alpha=alpha)
    if steps is None:
        duration = 0.8 * crossing_time(packing, impact_speed) if duration is None else duration
        if not (np.isfinite(duration) and duration > 0):
            raise ValueError(f"duration={duration!r} must be a finite time > 0 (in τ)")
        steps = int(np.ceil(duration / dt))
    if int(steps) != steps or steps < 1:
        raise ValueError(f"steps={steps!r} must be an integer >= 1")
    steps = int(steps)
    interval = max(1, steps // DEFAULT_REPORTS) if interval is None else interval
    if int(interval) != interval or interval < 1:
        raise ValueError(f"interval={interval!r} must be an integer >= 1 (steps)")
    _, properties = get_platform(platform, precision=precision, threads=threads)
    simulation = make_simulation(packing, dt=dt, platform=platform, precision=precision,
                                 threads=threads, integrator=integrator, K=K, alpha=alpha,
                                 max_overlap=max_overlap)
    set_velocities(simulation, v0)
    parameters = dict(impact_speed=float(impact_speed), dt=float(dt), steps=steps,
                      interval=int(interval), platform=platform,
                      precision=platform_precision(platform, properties),
                      threads=threads, integrator=integrator, K=float(K), alpha=float(alpha),
                      bin_width=float(bins.width), bin_origin=float(bins.origin))
    units = dict(impact_speed="sigma/tau", dt="tau", K="K", bin_width="sigma",
                 bin_origin="sigma")
    writer = MemoryWriter() if output is None else RunWriter(output, packing, overwrite=overwrite)
    try:
        writer.write_parameters(parameters, units)
        thermo = ThermoReporter(writer, interval, packing)
        simulation.reporters += [BinnedVelocityReporter(writer, interval, bins), thermo]
        start = _time.perf_counter()
        # report the initial state, then step in report-sized chunks for the progress bar
        state = simulation.context.getState(getPositions=True, getVelocities=True,
                                            getForces=True, getEnergy=True)
        for reporter in simulation.reporters:
            reporter.report(simulation, state)
        # disable=None: tqdm stays quiet when stderr is not a terminal (logs, CI)
        with tqdm(total=steps, disable=None if progress else True, unit="step",
                  desc="impulse") as bar:
            done = 0
            while done < steps:
                chunk = min(interval, steps - done)
                simulation.step(chunk)
                done += chunk
                bar.update(chunk)
                bar.set_postfix(t=f"{simulation.currentStep * dt:.4g}",
                                dE=f"{thermo.last_drift:.1e}", overlap=f"{thermo.max_overlap:.3g}")
        wall = _time.perf_counter() - start
    finally:
        writer.close()
    streams = writer.arrays() if output is None else {
        k: v for k, v in load_run(output).items() if k in ("bins", "thermo")}
    return ImpulseRun(packing, parameters, streams, None if output is None else str(output),
                      wall, bins)
