"""Side-by-side speed of this package (OpenMM) and LAMMPS on the same hexagonal impulse.

The problem
-----------
``hexagonal(nx, ny, orientation="layers", mass_disorder=0.1, seed=1)``: N touching unit
disks (diameter σ = 1) on a triangular lattice, open in x, periodic in y, masses
1 + 0.1 ξ (Gaussian ξ).  Contact law: the one-sided Hertz potential
V = K (max(0, σ − r)/σ)^{5/2} with K = 1, i.e. the repulsive normal force
F = (5/2)(K/σ)(δ/σ)^{3/2}, δ = σ − r; no damping, no friction.  At t = 0 the leftmost
column (the first layer of grains) moves at U_p = 1 along x, everything else is at rest.
Velocity Verlet with dt = 0.005 τ.  Sizes are rounded to nx × ny with nx = 40 ny
(4000 → 400 × 10, 16000 → 800 × 20, 64000 → 1600 × 40).

The engines
-----------
* ``openmm-cpu[<force>]``: this package's ``build_system`` (with ``contact_force=<force>``
  when ``build_system`` takes that keyword) and ``openmm.VerletIntegrator(dt)`` on the
  CPU platform with ``Threads`` = 1, 2, ...  (OpenMM's Verlet integrator is leapfrog:
  the same positions as velocity Verlet; its velocities are synchronised when read.)
  With ``contact_force="plugin"`` the integrator is the plugin's leapfrog
  (``openmm_granular.engine.law.plugin.verlet_integrator``: the same scheme without OpenMM's
  per-particle overhead), as ``make_simulation`` chooses it.
* ``openmm-reference[plugin]``: the same with the native Hertz force on the Reference
  platform (double precision), in every thread group: the Reference platform itself is
  serial and ignores ``Threads``, but the plugin's pair loop runs on ``threads`` = the
  group's thread count (the plugin's helper threads).  Reference's per-step integration floor is
  about half the CPU platform's, so this is usually our fastest CPU path.
* ``openmm-reference[custom]``: the ``CustomNonbondedForce`` on the Reference platform
  (serial, about 100× slower): only for N <= ``--reference-max-n`` and only in the
  1-thread group (the first group when ``--threads`` has no 1).
* ``openmm-empty`` and ``openmm-empty-reference``: the same particles and masses with no
  force at all, on the CPU and on the Reference platform: OpenMM's per-step floor there
  (integration, bookkeeping, call overhead), in every thread group.
* ``lammps-gran/hertz/history``: ``pair_style gran/hertz/history Kn 0 0 0 0 0``.
* ``lammps-granular``: ``pair_style granular`` + ``pair_coeff * * hertz Kn 0
  tangential linear_nohistory 0 0 damping velocity``.
* ``lammps-lepton``: ``pair_style lepton 1.0`` + ``pair_coeff * * "K*(1-r/σ)^2.5"``.

LAMMPS runs ``atom_style sphere``, ``dimension 2``, ``boundary s p p``, ``fix nve``
(velocity Verlet) + ``fix enforce2d``, ``neighbor 0.2 bin``, ``neigh_modify every 1 delay
0 check yes``, per-atom masses and initial state copied from the packing.  Both granular
styles write the Hertz force as F = Kn sqrt(R_eff) δ^{3/2} with R_eff = R_i R_j/(R_i + R_j)
(the 3D Hertz law; LAMMPS has no separate 2D contact law), so our
F = (5/2)(K/σ^{5/2}) δ^{3/2} needs Kn = (5/2) K σ^{-5/2} / sqrt(σ/4) = 5 K/σ^3 for σ = 1
disks (R_eff = 1/4).  Before timing, every engine's pair force is checked against
:func:`openmm_granular.engine.law.forces.hertz_force_magnitude` on isolated pairs at several overlaps
(and, for LAMMPS, with relative velocities, so that any damping or friction would show).

More than one thread: LAMMPS with its OPENMP package (``-sf omp -pk omp N``; the PyPI
wheel has it); a style without an ``/omp`` variant (``granular``) then runs its pair loop
serially while neighbour lists and ``fix nve/omp`` are threaded.  One thread: plain
(unsuffixed) LAMMPS styles.

How it is timed
---------------
Every engine runs in its own worker process (so that OpenMP and OpenMM thread pools never
share a process).  For each N and thread count, the workers are built and warmed up
(``WARMUP_STEPS`` steps, which also do LAMMPS's ``run`` setup), then timed round robin:
engine A repeat 1, engine B repeat 1, ..., engine A repeat 2, ...  Only
``integrator.step(steps)`` (OpenMM) or ``run steps pre no post no`` (LAMMPS) is inside the
timer.  The median over ``--repeats`` is reported as µs/step.  Per N and thread count the
ratio table gives the fastest LAMMPS style, both OpenMM floors (no force, CPU and
Reference), openmm-cpu[<force>] / the fastest LAMMPS style, and **best ours**: the fastest
OpenMM engine with a force (any platform, any contact force: openmm-cpu[*] or
openmm-reference[*]) at that N and thread count, its µs/step and best ours / fastest
LAMMPS, the target number (<= 1.0 means we are at least as fast as LAMMPS).  The repeats
continue one trajectory, so later repeats see a longer front (more contacts); every
engine sees the same sequence.

Every engine integrates the same number of steps, so after the run they all sit at the
same time t = (WARMUP_STEPS + repeats × steps) dt.  To show that they did the same physics
the table gives, per engine: the x of the fastest grain, the front (largest x of a grain
with |v| > 1e-3 U_p), the relative energy drift (E(t) − E(0))/E(0) with E computed by one
numpy routine for all engines (LAMMPS's granular styles do not tally energy), and the
largest distance of a grain from where the reference engine (openmm-reference[custom],
else openmm-reference[plugin] with the fewest threads, else the first engine) put it.

Run
---
From the repository root, with ``pip install -e ".[bench]"``::

    python benchmarks/compare_lammps.py
    python benchmarks/compare_lammps.py --sizes 4000 --threads 1 --steps 400 --repeats 1

Reduced units throughout (σ, m, K, τ = σ (m/K)^{1/2}; OpenMM's nm, amu, kJ/mol, ps and
LAMMPS's ``units lj`` map onto them 1:1); timings are wall-clock.
"""

from __future__ import annotations

import argparse
import csv
import ctypes
import importlib
import inspect
import json
import math
import multiprocessing as mp
import os
import platform as _platform
import statistics
import sys
import time
import traceback
from pathlib import Path

import numpy as np
import openmm

from openmm_granular.engine.model.contacts import find_contacts
from openmm_granular.engine.law.forces import hertz_energy, hertz_force_magnitude
from openmm_granular.engine.model.impulse import Bins, impulse_velocities
from openmm_granular.engine.model.lattices import grain_spacing, hexagonal
from openmm_granular.engine.model.packing import Packing
from openmm_granular.engine.law.system import build_system, get_platform

#: Impact speed U_p of the leftmost column, in σ/τ.
IMPACT_SPEED = 1.0

#: Relative mass disorder ε (masses 1 + ε ξ).
MASS_DISORDER = 0.1

#: Seed of the masses.
SEED = 1

#: Time step, in τ.
DT = 0.005

#: Contact stiffness K and grain diameter σ (reduced units).
K = 1.0
SIGMA = 1.0

#: Steps every engine takes before it is timed (LAMMPS: includes the run setup).
WARMUP_STEPS = 50

#: LAMMPS neighbour skin, in σ.
SKIN = 0.2

#: A grain with |v| above this fraction of U_p counts as reached by the front.
FRONT_LEVEL = 1e-3

#: Aspect ratio nx / ny of the lattice.
ASPECT = 40

#: Overlaps δ/σ of the pair-force check.
CHECK_OVERLAPS = (1e-3, 1e-2, 0.05, 0.1, 0.3)

#: Largest relative pair-force error accepted: double-precision engines (LAMMPS, OpenMM
#: Reference), and OpenMM CPU (single-precision forces: δ = σ − r loses ~1e-7 σ).
CHECK_TOLERANCE = 1e-6
CHECK_TOLERANCE_SINGLE = 1e-3

#: Largest N for which openmm-reference[custom] runs by default (it is ~100× slower; the
#: Reference platform with the plugin runs at every N).
REFERENCE_MAX_N = 4000

FORCES = ("custom", "plugin")
LAMMPS_STYLES = ("gran/hertz/history", "granular", "lepton")
#: The no-force OpenMM engines (per-step floors): no physics to check after the run.
EMPTY_KINDS = ("openmm-empty", "openmm-empty-reference")
#: OpenMM engines with the Hertz force: the candidates for "best ours".
OURS_KINDS = ("openmm-cpu", "openmm-reference")
ENGINE_KINDS = OURS_KINDS + EMPTY_KINDS + tuple(f"lammps-{s}" for s in LAMMPS_STYLES)

#: Hertz constant of the LAMMPS granular styles: F = Kn sqrt(R_eff) δ^{3/2}, R_eff = σ/4.
LAMMPS_KN = 2.5 * K / SIGMA**2.5 / math.sqrt(SIGMA / 4.0)


class EngineUnavailable(RuntimeError):
    """An engine that cannot run here (plugin not built, style missing): skipped."""


class ForceMismatch(RuntimeError):
    """An engine whose pair force differs from the package's Hertz force."""


# --------------------------------------------------------------------------- problem


def lattice_shape(n):
    """Lattice (nx, ny) with nx = ASPECT ny and nx ny ≈ n (ny >= 3)."""
    ny = max(3, int(round(math.sqrt(n / ASPECT))))
    nx = max(2, int(round(n / ny)))
    return nx, ny


def make_problem(nx, ny):
    """The packing and its initial velocities (n, 2): U_p on the leftmost column only."""
    packing = hexagonal(nx, ny, orientation="layers", mass_disorder=MASS_DISORDER, seed=SEED)
    spacing = grain_spacing(packing)
    x0 = float(packing.positions[:, 0].min())
    # a bin one layer wide, centred on the first layer: it holds that column only (the
    # package's default 1 σ bin would also hold the second layer, √3/2 σ further on)
    bins = Bins(x0 - 0.5 * spacing, spacing, 1)
    return packing, impulse_velocities(packing, IMPACT_SPEED, bins=bins)


def total_energy(packing, positions, velocities):
    """Kinetic + Hertz energy of a state, in K (the same routine for every engine)."""
    kinetic = 0.5 * float(np.sum(packing.masses * np.sum(velocities**2, axis=1)))
    c = find_contacts(positions, packing.radii, packing.box, packing.periodic)
    potential = float(np.sum(hertz_energy(c.distance, c.sigma, K=K)))
    return kinetic + potential


def front(positions, velocities):
    """(x of the fastest grain, largest x of a grain with |v| > FRONT_LEVEL U_p), in σ."""
    speed = np.hypot(velocities[:, 0], velocities[:, 1])
    moving = speed > FRONT_LEVEL * IMPACT_SPEED
    return (float(positions[np.argmax(speed), 0]),
            float(positions[moving, 0].max()) if moving.any() else float("nan"))


def wrapped_distance(a, b, box, periodic):
    """Largest distance between two sets of positions (minimum image along periodic axes)."""
    d = np.asarray(a, float) - np.asarray(b, float)
    for axis in range(2):
        if periodic[axis]:
            d[:, axis] -= box[axis] * np.round(d[:, axis] / box[axis])
    return float(np.max(np.hypot(d[:, 0], d[:, 1])))


def reference_force(overlaps):
    """The package's Hertz force magnitude at r = σ − δ, in K/σ."""
    return hertz_force_magnitude(SIGMA - np.asarray(overlaps, float), SIGMA, K=K)


# ---------------------------------------------------------------------------- OpenMM


def build_kwargs(contact_force, threads=1):
    """Keyword arguments of build_system for a contact force, or EngineUnavailable.

    ``contact_force`` goes in when build_system takes it; so does ``threads`` for the
    plugin (the threads of its own pair loop), when build_system takes that.
    """
    parameters = inspect.signature(build_system).parameters
    if "contact_force" not in parameters:
        if contact_force == "custom":
            return {}  # build_system before the plugin: the CustomNonbondedForce
        raise EngineUnavailable(f"build_system has no contact_force keyword, so no "
                                f"contact_force={contact_force!r}")
    kwargs = {"contact_force": contact_force}
    if contact_force == "plugin" and "threads" in parameters:
        kwargs["threads"] = int(threads)
    return kwargs


def _openmm_system(packing, contact_force, max_overlap=0.1, threads=1):
    kwargs = build_kwargs(contact_force, threads)
    try:
        system, _ = build_system(packing, max_overlap=max_overlap, **kwargs)
    except Exception as exc:  # noqa: BLE001 - a plugin that is not there, or broken
        if contact_force == "custom":
            raise
        raise EngineUnavailable(f"build_system(contact_force={contact_force!r}) raised "
                                f"{type(exc).__name__}: {exc}") from exc
    if contact_force != "custom" and any(isinstance(f, openmm.CustomNonbondedForce)
                                         for f in system.getForces()):
        raise EngineUnavailable(f"build_system(contact_force={contact_force!r}) returned the "
                                f"CustomNonbondedForce")
    return system


def _context(system, dt, platform, properties, contact_force):
    # as make_simulation does: with the plugin's force, the plugin's leapfrog (the scheme of
    # openmm.VerletIntegrator without its per-particle overhead)
    if contact_force == "plugin":
        from openmm_granular.engine.law.plugin import verlet_integrator

        integrator = verlet_integrator(float(dt))
    else:
        integrator = openmm.VerletIntegrator(float(dt))
    try:
        context = openmm.Context(system, integrator, platform, properties)
    except Exception as exc:  # noqa: BLE001
        if contact_force in (None, "custom"):
            raise
        raise EngineUnavailable(f"contact_force={contact_force!r} on the "
                                f"{platform.getName()} platform: {exc}") from exc
    return context, integrator


def check_openmm_pair(contact_force, platform, properties, threads=1, overlaps=CHECK_OVERLAPS):
    """Largest relative error of the OpenMM pair force over isolated pairs at ``overlaps``."""
    overlaps = np.asarray(overlaps, float)
    k = overlaps.size
    x = np.column_stack([np.full(k, 2.0), 2.0 + SIGMA - overlaps]).ravel()
    y = np.repeat(1.5 + 3.0 * np.arange(k), 2)
    pairs = Packing(np.column_stack([x, y]), np.full(2 * k, 0.5 * SIGMA), np.ones(2 * k),
                    [6.0, 3.0 * k], (False, True), "pair-check")
    system = _openmm_system(pairs, contact_force, max_overlap=1.0, threads=threads)
    context, _ = _context(system, DT, platform, properties, contact_force)
    context.setPositions(np.column_stack([pairs.positions, np.zeros(2 * k)]))
    f = np.asarray(context.getState(getForces=True).getForces(asNumpy=True)._value)
    return _pair_error(f[1::2, 0], f[1::2, 1], f[0::2, 0], overlaps)


def _pair_error(fx_right, fy_right, fx_left, overlaps):
    """Largest relative error: +F on the right grain, −F on the left one, no f_y."""
    ref = reference_force(overlaps)
    err = np.concatenate([np.abs(fx_right / ref - 1), np.abs(-fx_left / ref - 1),
                          np.abs(fy_right) / ref])
    return float(err.max())


class OpenMMEngine:
    """One OpenMM context of the problem (Hertz or no force, on CPU or Reference).

    ``threads`` is the CPU platform's ``Threads`` there; on Reference (serial) it only
    sets the plugin's pair-loop threads.
    """

    def __init__(self, spec):
        self.packing, v0 = make_problem(spec["nx"], spec["ny"])
        kind, threads, contact_force = spec["kind"], spec["threads"], spec["contact_force"]
        name = "Reference" if kind in ("openmm-reference", "openmm-empty-reference") else "CPU"
        platform, properties = get_platform(name, threads=threads if name == "CPU" else None)
        self.info = {"platform": name, "openmm_version": openmm.__version__}
        if kind in EMPTY_KINDS:
            system = openmm.System()
            for mass in self.packing.masses:
                system.addParticle(float(mass))
            contact_force = None
        else:
            tolerance = CHECK_TOLERANCE_SINGLE if name == "CPU" else CHECK_TOLERANCE
            # the plugin's own pair loop: the group's threads on either platform
            force_threads = threads
            error = check_openmm_pair(contact_force, platform, properties, force_threads)
            self.info.update(pair_check_max_rel_error=error, pair_check_tolerance=tolerance)
            if not error <= tolerance:
                raise ForceMismatch(f"{spec['label']}: pair force differs from the package's "
                                    f"Hertz force by {error:.3g} (relative) > {tolerance:g}")
            system = _openmm_system(self.packing, contact_force, threads=force_threads)
            self.info["forces"] = [f"{type(f).__name__}:{f.getName()}" for f in system.getForces()]
            self.info["build_system_kwargs"] = build_kwargs(contact_force, force_threads)
            if "threads" in self.info["build_system_kwargs"]:
                self.info["force_threads"] = self.info["build_system_kwargs"]["threads"]
        self.context, self.integrator = _context(system, DT, platform, properties,
                                                 contact_force)
        self.masses = self.packing.masses
        self.context.setPositions(np.column_stack([self.packing.positions,
                                                   np.zeros(self.packing.n)]))
        # leapfrog stores v(t − dt/2): shift the synchronous v(0) back by dt/2 f(0)/m
        f0 = self._forces()
        v = v0 - 0.5 * DT * f0 / self.masses[:, None]
        self.context.setVelocities(np.column_stack([v, np.zeros(self.packing.n)]))
        if name == "CPU":
            self.info["threads"] = int(platform.getPropertyValue(self.context, "Threads"))
        else:
            self.info["threads"] = 1  # the Reference platform is serial
        self.integrator.step(spec["warmup"])

    def _forces(self):
        state = self.context.getState(getForces=True)
        return np.asarray(state.getForces(asNumpy=True)._value)[:, :2]

    def run(self, steps):
        t0 = time.perf_counter()
        self.integrator.step(steps)
        return time.perf_counter() - t0

    def final(self):
        state = self.context.getState(getPositions=True, getVelocities=True, getForces=True)
        x = np.asarray(state.getPositions(asNumpy=True)._value)[:, :2]
        v = np.asarray(state.getVelocities(asNumpy=True)._value)[:, :2]
        f = np.asarray(state.getForces(asNumpy=True)._value)[:, :2]
        return x, v + 0.5 * DT * f / self.masses[:, None]


# ---------------------------------------------------------------------------- LAMMPS


def _preload_mpi():
    """Load the MPICH library that the PyPI lammps wheel links to (libmpi.so.12).

    The wheel does not bundle it; ``pip install "lammps[mpi]"`` installs the ``mpich``
    wheel, which puts it in the environment's ``lib/``, off the loader's path.  Loading it
    by full path with RTLD_GLOBAL first satisfies liblammps's dependency, so neither
    LD_LIBRARY_PATH nor a re-exec is needed.  Returns the path loaded, or None.
    """
    from importlib import metadata

    try:
        files = metadata.files("mpich") or []
    except metadata.PackageNotFoundError:
        return None
    for f in files:
        if f.name == "libmpi.so.12":
            path = str(f.locate().resolve())
            ctypes.CDLL(path, mode=ctypes.RTLD_GLOBAL)
            return path
    return None


def open_lammps(threads):
    """A LAMMPS instance (OPENMP suffix for threads > 1), and the MPI library loaded."""
    try:
        import lammps
    except ImportError as exc:
        raise EngineUnavailable('the lammps Python package is not installed: '
                                'pip install -e ".[bench]" (or "lammps[mpi]")') from exc
    mpi = _preload_mpi() if sys.platform.startswith("linux") else None
    args = ["-log", "none", "-screen", "none", "-nocite"]
    if threads > 1:
        args += ["-sf", "omp", "-pk", "omp", str(threads)]
    try:
        lmp = lammps.lammps(cmdargs=args)
    except OSError as exc:
        raise EngineUnavailable(f"liblammps would not load ({exc}); its MPI library comes "
                                f'with pip install "lammps[mpi]" (the mpich wheel)') from exc
    if threads > 1 and not lmp.has_package("OPENMP"):
        lmp.close()
        raise EngineUnavailable("this LAMMPS build has no OPENMP package: only 1 thread")
    return lmp, mpi


def _num(value):
    """A number for a LAMMPS command, to full double precision."""
    return repr(float(value))


def _lammps_pair_commands(style):
    if style == "gran/hertz/history":
        # Kn Kt gamma_n gamma_t xmu dampflag: no tangential spring, no damping, no friction
        return [f"pair_style gran/hertz/history {_num(LAMMPS_KN)} 0.0 0.0 0.0 0.0 0",
                "pair_coeff * *"]
    if style == "granular":
        return ["pair_style granular",
                f"pair_coeff * * hertz {_num(LAMMPS_KN)} 0.0 tangential linear_nohistory 0.0 0.0 "
                f"damping velocity"]
    if style == "lepton":
        return [f"pair_style lepton {_num(SIGMA)}",
                f'pair_coeff * * "{_num(K)}*(1-r/{_num(SIGMA)})^2.5"']
    raise ValueError(f"unknown LAMMPS style {style!r}")


def _lammps_system(lmp, style, positions, velocities, masses, box, boundary):
    """Set up an atom_style sphere 2D system with per-atom masses and the pair style."""
    n = len(masses)
    lmp.commands_list([
        "units lj", "dimension 2", "atom_style sphere", "atom_modify map array",
        f"boundary {boundary}", "comm_modify vel yes",
        f"region box block 0 {_num(box[0])} 0 {_num(box[1])} -0.5 0.5", "create_box 1 box",
    ])
    x3 = np.column_stack([positions, np.zeros(n)])
    v3 = np.column_stack([velocities, np.zeros(n)])
    created = lmp.create_atoms(n, list(range(1, n + 1)), [1] * n, x3.ravel().tolist(),
                               v3.ravel().tolist())
    if created != n:
        raise RuntimeError(f"LAMMPS created {created} of {n} atoms")
    lmp.command(f"set type 1 diameter {_num(SIGMA)}")
    ids = lmp.numpy.extract_atom("id")[:n]
    rmass = lmp.numpy.extract_atom("rmass")
    rmass[:n] = np.asarray(masses, float)[ids - 1]
    lmp.commands_list(_lammps_pair_commands(style) + [
        f"neighbor {_num(SKIN)} bin", "neigh_modify every 1 delay 0 check yes",
        "fix integrate all nve", "fix flat all enforce2d", f"timestep {_num(DT)}",
        "thermo 0", "thermo_style custom step",
    ])


def _lammps_state(lmp, n):
    """Positions, velocities and forces (n, 2), ordered by atom ID."""
    nlocal = lmp.extract_global("nlocal")
    if nlocal != n:
        raise RuntimeError(f"LAMMPS holds {nlocal} of {n} atoms (atoms lost?)")
    order = np.argsort(lmp.numpy.extract_atom("id")[:n])
    return tuple(np.array(lmp.numpy.extract_atom(name)[:n][order][:, :2])
                 for name in ("x", "v", "f"))


def check_lammps_pair(style, threads, overlaps=CHECK_OVERLAPS):
    """Largest relative error of a LAMMPS style's pair force (pairs with relative velocity)."""
    overlaps = np.asarray(overlaps, float)
    k = overlaps.size
    x = np.column_stack([np.full(k, 2.0), 2.0 + SIGMA - overlaps]).ravel()
    y = np.repeat(1.5 + 3.0 * np.arange(k), 2)
    # approaching and sliding: normal damping or friction would add to the force
    v = np.tile([[0.5, 0.3], [-0.5, -0.2]], (k, 1))
    lmp, _ = open_lammps(threads)
    try:
        _lammps_system(lmp, style, np.column_stack([x, y]), v, np.ones(2 * k),
                       (6.0, 3.0 * k), "f f p")
        lmp.command("run 0")
        _, _, f = _lammps_state(lmp, 2 * k)
    finally:
        lmp.close()
    return _pair_error(f[1::2, 0], f[1::2, 1], f[0::2, 0], overlaps)


class LammpsEngine:
    """One LAMMPS instance of the problem with one pair style."""

    def __init__(self, spec):
        style, threads = spec["kind"][len("lammps-"):], spec["threads"]
        self.packing, v0 = make_problem(spec["nx"], spec["ny"])
        self.n = self.packing.n
        lmp, mpi = open_lammps(threads)
        self.lmp = lmp
        self.info = {"lammps_version": lmp.version(), "mpi_library": mpi}
        suffixed = f"{style}/omp"
        if threads > 1:
            pair = suffixed if lmp.has_style("pair", suffixed) else f"{style} (no /omp variant)"
            self.info.update(pair_style=pair, fix="nve/omp", accelerator="OPENMP")
        else:
            self.info.update(pair_style=style, fix="nve", accelerator="none")
        if not lmp.has_style("pair", style):
            raise EngineUnavailable(f"this LAMMPS build has no pair_style {style}")
        error = check_lammps_pair(style, threads)
        self.info.update(pair_check_max_rel_error=error, pair_check_tolerance=CHECK_TOLERANCE)
        if not error <= CHECK_TOLERANCE:
            raise ForceMismatch(f"{spec['label']}: pair force differs from the package's "
                                f"Hertz force by {error:.3g} (relative) > {CHECK_TOLERANCE:g}")
        _lammps_system(lmp, style, self.packing.positions, v0, self.packing.masses,
                       self.packing.box, "s p p")
        lmp.command(f"run {int(spec['warmup'])}")
        self.info["threads"] = int(lmp.extract_setting("nthreads"))

    def run(self, steps):
        t0 = time.perf_counter()
        self.lmp.command(f"run {int(steps)} pre no post no")
        return time.perf_counter() - t0

    def final(self):
        x, v, _ = _lammps_state(self.lmp, self.n)
        return x, v


# --------------------------------------------------------------------------- workers


def _worker(conn, spec):
    """Worker process: build one engine, then answer ("run", steps) and ("final",)."""
    try:
        engine = (LammpsEngine if spec["kind"].startswith("lammps-") else OpenMMEngine)(spec)
    except EngineUnavailable as exc:
        conn.send(("unavailable", str(exc)))
        return
    except Exception as exc:  # noqa: BLE001 - reported to the parent
        conn.send(("failed", f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}"))
        return
    conn.send(("ready", engine.info))
    while True:
        message = conn.recv()
        try:
            if message[0] == "run":
                conn.send(("time", engine.run(message[1])))
            elif message[0] == "final":
                conn.send(("final", engine.final()))
            else:
                return
        except Exception as exc:  # noqa: BLE001
            conn.send(("failed", f"{type(exc).__name__}: {exc}\n{traceback.format_exc()}"))
            return


class Worker:
    """The parent's handle on one engine's worker process."""

    def __init__(self, spec):
        self.spec = spec
        ctx = mp.get_context("spawn")
        self.conn, child = ctx.Pipe()
        # the child inherits the environment at start: its OpenMP thread count
        saved = os.environ.get("OMP_NUM_THREADS")
        os.environ["OMP_NUM_THREADS"] = str(spec["threads"])
        try:
            self.process = ctx.Process(target=_worker, args=(child, spec), daemon=True)
            self.process.start()
        finally:
            if saved is None:
                del os.environ["OMP_NUM_THREADS"]
            else:
                os.environ["OMP_NUM_THREADS"] = saved
        child.close()

    def receive(self, expected):
        try:
            tag, payload = self.conn.recv()
        except EOFError:
            code = self.process.join(5) or self.process.exitcode
            raise RuntimeError(f"{self.spec['label']}: worker died (exit code {code})") from None
        if tag == "failed":
            raise RuntimeError(f"{self.spec['label']} failed: {payload}")
        if tag == "unavailable":
            raise EngineUnavailable(payload)
        if tag != expected:
            raise RuntimeError(f"{self.spec['label']}: expected {expected!r}, got {tag!r}")
        return payload

    def request(self, *message):
        self.conn.send(message)
        return self.receive({"run": "time", "final": "final"}[message[0]])

    def close(self):
        try:
            self.conn.send(("quit",))
        except (BrokenPipeError, OSError):
            pass
        self.process.join(10)
        if self.process.is_alive():
            self.process.terminate()
            self.process.join(5)


# ------------------------------------------------------------------------- benchmark


def engine_specs(nx, ny, threads, *, forces, kinds, with_reference):
    """The engines of one (N, threads) group, in run order.

    openmm-reference[custom] only where ``with_reference`` (N <= --reference-max-n, the
    1-thread group); openmm-reference[plugin] (any force but custom) in every group.
    """
    specs = []

    def add(kind, contact_force=None):
        label = kind + (f"[{contact_force}]" if contact_force else "")
        specs.append(dict(kind=kind, contact_force=contact_force, threads=threads, nx=nx,
                          ny=ny, warmup=WARMUP_STEPS, label=label))

    for force in forces:
        if "openmm-cpu" in kinds:
            add("openmm-cpu", force)
    for force in forces:
        if force != "custom" and "openmm-reference" in kinds:
            add("openmm-reference", force)
    for kind in EMPTY_KINDS:
        if kind in kinds:
            add(kind)
    for style in LAMMPS_STYLES:
        if f"lammps-{style}" in kinds:
            add(f"lammps-{style}")
    if with_reference and "openmm-reference" in kinds and "custom" in forces:
        add("openmm-reference", "custom")  # last: by far the slowest
    return specs


def bench_group(nx, ny, threads, *, steps, repeats, forces, kinds, with_reference, log):
    """Build, warm up and time the engines of one (N, threads) group, round robin."""
    packing, v0 = make_problem(nx, ny)
    e0 = total_energy(packing, packing.positions, v0)
    rows, workers = [], []
    load = os.getloadavg()[0] if hasattr(os, "getloadavg") else None
    try:
        for spec in engine_specs(nx, ny, threads, forces=forces, kinds=kinds,
                                 with_reference=with_reference):
            t0 = time.perf_counter()
            worker = Worker(spec)
            row = dict(n=int(packing.n), nx=nx, ny=ny, threads=threads, engine=spec["label"],
                       kind=spec["kind"], contact_force=spec["contact_force"],
                       load_average_before=load)
            try:
                row["info"] = worker.receive("ready")
            except EngineUnavailable as exc:
                worker.close()
                row.update(status="skipped", reason=str(exc))
                rows.append(row)
                log(f"# N={packing.n} threads={threads} {spec['label']}: SKIPPED: {exc}")
                continue
            row.update(status="ok", samples_us_per_step=[])
            log(f"# N={packing.n} threads={threads} {spec['label']}: ready in "
                f"{time.perf_counter() - t0:.1f} s {_info_line(row['info'])}")
            workers.append((worker, row))
            rows.append(row)
        for rep in range(repeats):
            for worker, row in workers:  # round robin: a load spike hits every engine
                seconds = worker.request("run", steps)
                row["samples_us_per_step"].append(seconds / steps * 1e6)
            log(f"# N={packing.n} threads={threads} repeat {rep + 1}/{repeats}: " + ", ".join(
                f"{r['engine']} {r['samples_us_per_step'][-1]:.0f}" for _, r in workers)
                + " µs/step")
        for worker, row in workers:
            x, v = worker.request("final")
            row["us_per_step"] = statistics.median(row["samples_us_per_step"])
            row["steps_per_s"] = 1e6 / row["us_per_step"]
            if row["kind"] not in EMPTY_KINDS:
                if not (np.all(np.isfinite(x)) and np.all(np.isfinite(v))):
                    raise RuntimeError(f"{row['engine']}: non-finite state after the run")
                row["front_x_fastest"], row["front_x_level"] = front(x, v)
                if row["front_x_level"] > packing.positions[:, 0].max() - 2.0:
                    log(f"# warning: {row['engine']}: the front reached the far end of the "
                        f"lattice; use fewer --steps/--repeats or a larger N")
                row["energy_drift"] = (total_energy(packing, x, v) - e0) / e0
                row["_positions"] = x
    finally:
        for worker, _ in workers:
            worker.close()
    return rows


def _info_line(info):
    keys = ("platform", "threads", "force_threads", "pair_style", "fix",
            "pair_check_max_rel_error", "forces")
    parts = []
    for k in keys:
        if k in info:
            v = info[k]
            parts.append(f"{k}={v:.2g}" if isinstance(v, float) else f"{k}={v}")
    return "(" + ", ".join(parts) + ")" if parts else ""


def add_deviations(rows):
    """Largest distance of each engine's final grains from the reference engine's, per N."""
    for n in sorted({r["n"] for r in rows}):
        group = [r for r in rows if r["n"] == n and "_positions" in r]
        if not group:
            continue
        ref = next((r for r in group if r["kind"] == "openmm-reference"
                    and r["contact_force"] == "custom"), None)
        if ref is None:
            refs = [r for r in group if r["kind"] == "openmm-reference"]
            ref = min(refs, key=lambda r: r["threads"]) if refs else group[0]
        packing, _ = make_problem(ref["nx"], ref["ny"])
        for r in group:
            r["deviation_reference"] = ref["engine"]
            r["max_deviation"] = wrapped_distance(r["_positions"], ref["_positions"],
                                                  packing.box, packing.periodic)
    for r in rows:
        r.pop("_positions", None)


def summarise(rows, forces):
    """Per (N, threads): the fastest LAMMPS style, openmm-cpu[force] / it, the floors, and
    best ours (the fastest OpenMM engine with a force, any platform and force) / it."""
    out = []
    for n, threads in sorted({(r["n"], r["threads"]) for r in rows}):
        group = [r for r in rows if r["n"] == n and r["threads"] == threads and r["status"] == "ok"]
        lammps = [r for r in group if r["kind"].startswith("lammps-")]
        best = min(lammps, key=lambda r: r["us_per_step"]) if lammps else None
        s = dict(n=n, threads=threads,
                 best_lammps=best["engine"] if best else None,
                 best_lammps_us_per_step=best["us_per_step"] if best else None)
        for force in forces:
            ours = next((r for r in group if r["kind"] == "openmm-cpu"
                         and r["contact_force"] == force), None)
            s[f"openmm_{force}_us_per_step"] = ours["us_per_step"] if ours else None
            s[f"ratio_{force}_over_best_lammps"] = (ours["us_per_step"] / best["us_per_step"]
                                                    if ours and best else None)
        for kind in EMPTY_KINDS:
            empty = next((r for r in group if r["kind"] == kind), None)
            s[f"{kind.replace('-', '_')}_us_per_step"] = empty["us_per_step"] if empty else None
        ours = [r for r in group if r["kind"] in OURS_KINDS]
        top = min(ours, key=lambda r: r["us_per_step"]) if ours else None
        s["best_ours"] = top["engine"] if top else None
        s["best_ours_us_per_step"] = top["us_per_step"] if top else None
        s["ratio_best_ours_over_best_lammps"] = (top["us_per_step"] / best["us_per_step"]
                                                 if top and best else None)
        out.append(s)
    return out


def _fmt(value, spec):
    return "–" if value is None or (isinstance(value, float) and math.isnan(value)) \
        else format(value, spec)


def markdown_tables(rows, summary, forces):
    """The per-engine table and the ratio table, as Markdown."""
    lines = ["| N | threads | engine | µs/step | steps/s | × best LAMMPS | x fastest grain (σ) "
             "| front x: speed > 1e-3 U_p (σ) | energy drift | max Δr vs ref (σ) |",
             "|---:|---:|:---|---:|---:|---:|---:|---:|---:|---:|"]
    best = {(s["n"], s["threads"]): s["best_lammps_us_per_step"] for s in summary}
    for r in rows:
        head = f"| {r['n']} ({r['nx']}×{r['ny']}) | {r['threads']} | {r['engine']}"
        if r["status"] != "ok":
            lines.append(f"{head} | skipped: {r['reason'].splitlines()[0]} | | | | | | |")
            continue
        b = best.get((r["n"], r["threads"]))
        lines.append(
            f"{head} | {r['us_per_step']:.1f} | {r['steps_per_s']:.0f} "
            f"| {_fmt(r['us_per_step'] / b if b else None, '.2f')} "
            f"| {_fmt(r.get('front_x_fastest'), '.2f')} | {_fmt(r.get('front_x_level'), '.2f')} "
            f"| {_fmt(r.get('energy_drift'), '.2e')} | {_fmt(r.get('max_deviation'), '.2e')} |")
    ratio = ["| N | threads | fastest LAMMPS | LAMMPS µs/step | empty CPU µs/step "
             "| empty Reference µs/step | "
             + "".join(f"openmm-cpu[{f}] µs/step | ratio {f} / LAMMPS | " for f in forces)
             + "best ours | best ours µs/step | best ours / LAMMPS |",
             "|---:|---:|:---|---:|---:|---:|" + "---:|---:|" * len(forces) + ":---|---:|---:|"]
    for s in summary:
        ratio.append(
            f"| {s['n']} | {s['threads']} | {s['best_lammps'] or '–'} "
            f"| {_fmt(s['best_lammps_us_per_step'], '.1f')} "
            f"| {_fmt(s['openmm_empty_us_per_step'], '.1f')} "
            f"| {_fmt(s['openmm_empty_reference_us_per_step'], '.1f')} | "
            + "".join(f"{_fmt(s[f'openmm_{f}_us_per_step'], '.1f')} "
                      f"| {_fmt(s[f'ratio_{f}_over_best_lammps'], '.2f')} | " for f in forces)
            + f"{s['best_ours'] or '–'} | {_fmt(s['best_ours_us_per_step'], '.1f')} "
            f"| {_fmt(s['ratio_best_ours_over_best_lammps'], '.2f')} |")
    return "\n".join(lines), "\n".join(ratio)


# ------------------------------------------------------------------------------- CLI


def _int_list(text, name, minimum):
    try:
        values = [int(v) for v in text.split(",") if v.strip()]
    except ValueError:
        raise argparse.ArgumentTypeError(
            f"must be comma-separated integers, got {text!r}") from None
    if not values:
        raise argparse.ArgumentTypeError("is empty")
    bad = [v for v in values if v < minimum]
    if bad:
        raise argparse.ArgumentTypeError(f"values must be >= {minimum}, got {bad}")
    return list(dict.fromkeys(values))


def _positive_int(text, name):
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"must be an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {value}")
    return value


def _name_list(text, name, allowed):
    values = [v.strip() for v in text.split(",") if v.strip()]
    if not values:
        raise argparse.ArgumentTypeError("is empty")
    bad = [v for v in values if v not in allowed]
    if bad:
        raise argparse.ArgumentTypeError(
            f"unknown {bad}; use a comma-separated subset of {', '.join(allowed)}")
    return list(dict.fromkeys(values))


def parse_args(argv=None):
    """Command-line options (see ``--help``)."""
    parser = argparse.ArgumentParser(
        description="Speed of openmm-granular (OpenMM) against LAMMPS on the hexagonal "
                    "Hertz impulse (U_p = 1, dt = 0.005, mass disorder 0.1).")
    parser.add_argument("--sizes", default="4000,16000,64000",
                        type=lambda s: _int_list(s, "sizes", 12),
                        help="numbers of grains N, comma-separated (default 4000,16000,64000; "
                             f"rounded to nx × ny with nx = {ASPECT} ny)")
    parser.add_argument("--threads", default="1,2", type=lambda s: _int_list(s, "threads", 1),
                        help="thread counts, comma-separated (default 1,2)")
    parser.add_argument("--steps", default=4000, type=lambda s: _positive_int(s, "steps"),
                        help="steps per timed call (default 4000)")
    parser.add_argument("--repeats", default=3, type=lambda s: _positive_int(s, "repeats"),
                        help="timed calls per engine; the median is reported (default 3)")
    parser.add_argument("--forces", default="custom,plugin",
                        type=lambda s: _name_list(s, "forces", FORCES),
                        help="build_system contact_force values for OpenMM (default "
                             "custom,plugin; plugin is skipped where build_system lacks it)")
    parser.add_argument("--engines", default=",".join(ENGINE_KINDS),
                        type=lambda s: _name_list(s, "engines", ENGINE_KINDS),
                        help="engines to run (default: all of " + ", ".join(ENGINE_KINDS) + ")")
    parser.add_argument("--reference-max-n", default=REFERENCE_MAX_N,
                        type=lambda s: _positive_int(s, "reference-max-n"),
                        help="run openmm-reference[custom] only for N up to this (default "
                             f"{REFERENCE_MAX_N}: it is ~100× slower; openmm-reference[plugin] "
                             "runs at every N)")
    parser.add_argument("--out", default="compare_lammps.json", type=Path,
                        help="results file, .json or .csv (default compare_lammps.json)")
    args = parser.parse_args(argv)
    if args.out.suffix.lower() not in (".json", ".csv"):
        parser.error(f"--out must end in .json or .csv, got {str(args.out)!r}")
    if not args.out.parent.exists():
        parser.error(f"--out: directory {str(args.out.parent)!r} does not exist")
    cores = os.cpu_count() or 1
    if max(args.threads) > cores:
        print(f"warning: --threads {max(args.threads)} exceeds the {cores} cores here",
              file=sys.stderr)
    return args


def _cpu_model():
    try:
        for line in Path("/proc/cpuinfo").read_text().splitlines():
            if line.startswith("model name"):
                return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return _platform.processor() or "unknown"


def _lammps_version():
    try:
        from importlib import metadata
        return metadata.version("lammps")
    except Exception:  # noqa: BLE001
        return None


def write_results(path, header, rows, summary, tables):
    if path.suffix.lower() == ".json":
        with open(path, "w", encoding="utf-8") as fh:
            json.dump({**header, "rows": rows, "summary": summary,
                       "markdown": "\n\n".join(tables)}, fh, indent=2, default=str)
            fh.write("\n")
        return
    keys = ["n", "nx", "ny", "threads", "engine", "kind", "contact_force", "status", "reason",
            "us_per_step", "steps_per_s", "front_x_fastest", "front_x_level", "energy_drift",
            "max_deviation", "deviation_reference", "load_average_before",
            "samples_us_per_step", "info"]
    with open(path, "w", encoding="utf-8", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=keys, extrasaction="ignore")
        writer.writeheader()
        for r in rows:
            writer.writerow({k: json.dumps(r[k]) if isinstance(r.get(k), (list, dict))
                             else r.get(k) for k in keys})
    # the ratios, one row per (N, threads), next to it
    with open(summary_path(path), "w", encoding="utf-8", newline="") as fh:
        writer = csv.DictWriter(fh, fieldnames=list(summary[0]) if summary else ["n"])
        writer.writeheader()
        writer.writerows(summary)


def summary_path(path):
    """Where a .csv results file's ratio table goes: <stem>_summary.csv."""
    return path.with_name(path.stem + "_summary.csv")


def main(argv=None):
    """Run the comparison, print the tables, write the results file."""
    args = parse_args(argv)

    def log(message):
        print(message, file=sys.stderr, flush=True)

    if any(k.startswith("lammps-") for k in args.engines):
        try:
            importlib.import_module("lammps")  # only to fail early with the install hint
        except ImportError:
            sys.exit('error: the lammps Python package is not installed: pip install -e '
                     '".[bench]" (or leave the lammps-* engines out of --engines)')
    if "plugin" in args.forces and "contact_force" not in inspect.signature(
            build_system).parameters:
        log("# contact_force=plugin: skipped, build_system has no contact_force keyword yet")
    if hasattr(os, "getloadavg") and os.getloadavg()[0] > 0.5:
        log(f"# warning: load average {os.getloadavg()[0]:.2f} on {os.cpu_count()} cores: "
            f"other processes are running, so timings (OpenMP ones most of all) will be "
            f"noisy")
    rows = []
    t_start = time.perf_counter()
    reference_threads = 1 if 1 in args.threads else args.threads[0]
    for n in args.sizes:
        nx, ny = lattice_shape(n)
        reference = nx * ny <= args.reference_max_n
        if not reference and "openmm-reference" in args.engines and "custom" in args.forces:
            log(f"# N={nx * ny}: openmm-reference[custom] skipped (N > --reference-max-n "
                f"{args.reference_max_n})")
        for threads in args.threads:
            rows += bench_group(nx, ny, threads, steps=args.steps, repeats=args.repeats,
                                forces=args.forces, kinds=args.engines,
                                with_reference=reference and threads == reference_threads,
                                log=log)
    add_deviations(rows)
    summary = summarise(rows, args.forces)
    tables = markdown_tables(rows, summary, args.forces)
    sim_time = (WARMUP_STEPS + args.repeats * args.steps) * DT
    header = dict(
        description="openmm-granular vs LAMMPS, hexagonal Hertz impulse",
        steps=args.steps, repeats=args.repeats, warmup_steps=WARMUP_STEPS, dt=DT,
        simulated_time=sim_time, impact_speed=IMPACT_SPEED, mass_disorder=MASS_DISORDER,
        seed=SEED, K=K, sigma=SIGMA, lammps_kn=LAMMPS_KN, lammps_skin=SKIN,
        front_level=FRONT_LEVEL, sizes_requested=args.sizes, threads=args.threads,
        forces=args.forces, engines=args.engines, reference_max_n=args.reference_max_n,
        openmm_version=openmm.__version__,
        lammps_package_version=_lammps_version(), numpy_version=np.__version__,
        python=sys.version.split()[0], cpu=_cpu_model(), cores=os.cpu_count(),
        load_average_end=os.getloadavg()[0] if hasattr(os, "getloadavg") else None,
        wall_seconds=time.perf_counter() - t_start,
    )
    print(f"openmm-granular vs LAMMPS: hexagonal impulse, U_p = {IMPACT_SPEED:g}, "
          f"mass disorder {MASS_DISORDER:g}, dt = {DT:g} τ; {args.steps} steps × "
          f"{args.repeats} repeats (median) after {WARMUP_STEPS} warm-up steps; states at "
          f"t = {sim_time:g} τ. OpenMM {openmm.__version__}, LAMMPS "
          f"{header['lammps_package_version']}; {header['cpu']} ({header['cores']} cores).")
    print()
    print(tables[0])
    print()
    print(tables[1])
    print()
    print("Wall-clock times on this machine under its current load; compare them only "
          "within one run.")
    write_results(args.out, header, rows, summary, tables)
    print(f"Results written to {args.out}"
          + (f" and {summary_path(args.out)}" if args.out.suffix.lower() == ".csv" else ""))
    return rows, summary


if __name__ == "__main__":
    main()
