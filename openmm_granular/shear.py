"""Shear modulus by a step strain through the periodic box (OpenMM triclinic box vectors).

A simple shear γ is applied affinely, x → x + γ y, together with the box: the second box
vector becomes b = (γ L_y, L_y).  OpenMM accepts it in its reduced form only, |b_x| <=
a_x/2, so |γ| <= L_x/(2 L_y).  The shear stress is recorded before and after the step;

    G = -(⟨σ_xy⟩_after - ⟨σ_xy⟩_before) / γ,

with σ the package's pressure tensor (positive in compression, :func:`~openmm_granular.
observables.stress_tensor`: the Cauchy shear stress is -σ_xy), its kinetic and contact
parts both included, the averages over time with block errors
(:func:`~openmm_granular.fluid.block_average`).  A solid keeps a finite G; a fluid's
stress relaxes back and G is consistent with 0.

In a hot state one step's jump γG drowns in the σ_xy noise (N = 256 fluctuating state,
γ = 1e-3: G = 0.09 ± 0.24).  :func:`square_strain` switches the strain 0, γ, 0, … many
times and fits the half-period means (a lock-in at the switching period; N = 256, γ =
1e-2, 40 cycles: error 0.01), and averages the response to every switch into the stress
relaxation modulus G(t): for a solid it settles at G, for a fluid it decays to 0.

The contacts of the sheared box are found in sheared coordinates (s, y) = (x - γ y, y),
where the box is rectangular: a pair closer than r_c in real space is closer than
r_c (1 + |γ|) along each sheared axis, so a cKDTree search with that (∞-norm) radius finds
them all, and the real separation is rebuilt from the sheared minimum image.

Reduced units: σ, m, K, τ; stresses and G in K/σ².
"""

from __future__ import annotations

from dataclasses import dataclass, fields
from pathlib import Path

import numpy as np

from .contacts import Contacts
from .fits import effective_samples
from .fluid import block_average
from .observables import stress_tensor
from .simulation import read_state

__all__ = ["check_shear", "sheared_contacts", "shear_stress", "StepStrain", "step_strain",
           "SquareStrain", "square_strain", "save_square_strain", "load_square_strain"]


def check_shear(box, gamma):
    """Refuse a strain outside OpenMM's reduced box form, |γ| L_y <= L_x / 2."""
    lx, ly = float(box[0]), float(box[1])
    if not np.isfinite(gamma):
        raise ValueError(f"gamma={gamma!r} must be a finite strain")
    if abs(gamma) * ly > 0.5 * lx:
        raise ValueError(f"gamma={gamma:g} tilts the box by {abs(gamma) * ly:.4g} σ, beyond "
                         f"OpenMM's reduced form |γ| L_y <= L_x/2 = {0.5 * lx:.4g} σ; use "
                         f"|γ| <= {0.5 * lx / ly:.4g}")
    return float(gamma)


def sheared_contacts(positions, radii, box, gamma):
    """Every pair in contact in a fully periodic box sheared by γ.

    Parameters
    ----------
    positions : ndarray, shape (n, 2)
        In σ (any periodic image).
    radii : ndarray, shape (n,)
        In σ.
    box : array_like, shape (2,)
        (L_x, L_y) of the unsheared box, in σ.
    gamma : float
        The shear, b = (γ L_y, L_y).

    Returns
    -------
    Contacts
    """
    from scipy.spatial import cKDTree

    gamma = check_shear(box, gamma)
    lx, ly = float(box[0]), float(box[1])
    x = np.asarray(positions, float)
    r = np.asarray(radii, float)
    sheared = np.column_stack([np.mod(x[:, 0] - gamma * x[:, 1], lx), np.mod(x[:, 1], ly)])
    reach = 2.0 * r.max() * (1.0 + abs(gamma))
    tree = cKDTree(sheared, boxsize=[lx, ly])
    pairs = tree.query_pairs(reach, p=np.inf, output_type="ndarray")
    i, j = (pairs[:, 0], pairs[:, 1]) if pairs.size else (np.zeros(0, int),) * 2
    d = sheared[j] - sheared[i]
    d[:, 1] -= ly * np.round(d[:, 1] / ly)
    d[:, 0] -= lx * np.round(d[:, 0] / lx)
    separation = np.column_stack([d[:, 0] + gamma * d[:, 1], d[:, 1]])
    separation[:, 0] -= lx * np.round(separation[:, 0] / lx)
    distance = np.hypot(separation[:, 0], separation[:, 1])
    sigma = r[i] + r[j]
    touch = distance < sigma
    order = np.lexsort((j[touch], i[touch]))
    return Contacts(i[touch][order], j[touch][order], distance[touch][order],
                    sigma[touch][order], separation[touch][order])


def shear_stress(positions, velocities, masses, radii, box, gamma, law):
    """σ_xy (kinetic + contact) of a sheared periodic box, in K/σ² (positive in compression).

    Parameters
    ----------
    positions, velocities : ndarray, shape (n, 2)
        In σ and σ/τ.
    masses, radii : ndarray, shape (n,)
    box : array_like, shape (2,)
        Unsheared (L_x, L_y), in σ.
    gamma : float
    law : ContactLaw
        The pair law (:func:`openmm_granular.forces.contact_law`).
    """
    contacts = sheared_contacts(positions, radii, box, gamma)
    _, force = law.pair_terms(contacts)
    kinetic, contact = stress_tensor(velocities, masses, contacts, force, box[0] * box[1])
    return float(0.5 * (kinetic[0, 1] + kinetic[1, 0] + contact[0, 1] + contact[1, 0]))


@dataclass(frozen=True)
class StepStrain:
    """A step-strain measurement.

    Attributes
    ----------
    time : ndarray
        Report times, in τ (the step at ``strain_time``).
    stress : ndarray
        σ_xy, in K/σ² (positive in compression).
    strain_time : float
    gamma : float
    modulus, error : float
        G and its one-standard-deviation uncertainty, in K/σ².
    affine : float
        The instantaneous jump -(σ_xy(just after the step) - σ_xy(last report before))/γ,
        K/σ²: the affine response before any non-affine relaxation (the last report
        before is up to ``interval`` steps earlier, so in a hot state it carries that
        much noise); a G far below it, or falling with γ, marks rearrangements.
    """

    time: np.ndarray
    stress: np.ndarray
    strain_time: float
    gamma: float
    modulus: float
    error: float
    affine: float = float("nan")


def _recorder(simulation, packing, law, interval):
    """A function ``record(steps, gamma)``: σ_xy every ``interval`` steps while it runs."""
    def record(steps, gamma):
        times, values = [], []
        for _ in range(steps // interval):
            simulation.step(interval)
            s = read_state(simulation)
            times.append(s.time)
            values.append(shear_stress(s.positions, s.velocities, packing.masses,
                                       packing.radii, packing.box, gamma, law))
        return np.array(times), np.array(values)

    return record


def _shear_box(simulation, packing, old, new):
    """Take the context from shear ``old`` to ``new``: box tilted, positions mapped affinely.

    x → x + (new - old) y maps every periodic image of the old box onto the same image of
    the new one, so OpenMM's unwrapped positions can be mapped as they are.
    """
    import openmm

    context = simulation.context
    state = context.getState(getPositions=True)
    a, _, c = state.getPeriodicBoxVectors(asNumpy=True)
    x = state.getPositions(asNumpy=True).value_in_unit(openmm.unit.nanometer).copy()
    x[:, 0] += (new - old) * x[:, 1]
    ly = float(packing.box[1])
    context.setPeriodicBoxVectors(a, openmm.Vec3(new * ly, ly, 0.0), c)
    context.setPositions(x)


def _check_steps(**steps):
    for name, value in steps.items():
        if int(value) != value or value < 1:
            raise ValueError(f"{name}={value!r} must be a number of steps >= 1")


def _check_box(packing, gamma):
    if not all(packing.periodic):
        raise ValueError("a strain through the box needs a packing periodic in x and y")
    return check_shear(packing.box, gamma)


def step_strain(simulation, packing, gamma, *, before, after, interval, law=None,
                settle=0, blocks=5):
    """Record σ_xy, shear the box by γ, record again; G from the jump.

    Parameters
    ----------
    simulation : openmm.app.Simulation
        Of ``packing`` (fully periodic, unsheared), at any state (e.g. the fluctuating
        state).
    packing : Packing
    gamma : float
        The step strain (small: 1e-3…1e-2).
    before, after : int
        Steps recorded before and after the step.
    interval : int
        Steps between stress reports.
    law : ContactLaw, optional
        Default: read from the simulation's system.
    settle : int
        Steps after the step left out of the average (the transient).
    blocks : int
        Blocks for each time average's error.

    Returns
    -------
    StepStrain
    """
    from .forces import contact_law

    gamma = _check_box(packing, gamma)
    _check_steps(before=before, after=after, interval=interval)
    if settle >= after:
        raise ValueError(f"settle={settle} must be shorter than after={after} steps")
    law = law or contact_law(simulation.system)
    box = packing.box
    record = _recorder(simulation, packing, law, interval)
    t0, s0 = record(before, 0.0)
    strain_time = float(t0[-1]) if t0.size else 0.0
    _shear_box(simulation, packing, 0.0, gamma)
    # the affine response: the sheared configuration at the instant of the step
    now = read_state(simulation)
    affine = -(shear_stress(now.positions, now.velocities, packing.masses, packing.radii, box,
                            gamma, law) - s0[-1]) / gamma
    t1, s1 = record(after, gamma)
    keep = t1 > strain_time + settle * simulation.integrator.getStepSize()._value
    mean0, err0 = block_average(s0, blocks=blocks)
    mean1, err1 = block_average(s1[keep], blocks=blocks)
    modulus = -(mean1 - mean0) / gamma
    error = float(np.hypot(err0, err1) / abs(gamma))
    return StepStrain(np.concatenate([t0, t1]), np.concatenate([s0, s1]), strain_time,
                      gamma, float(modulus), error, float(affine))


@dataclass(frozen=True)
class SquareStrain:
    """A square-wave (lock-in) strain measurement: the strain switched 0, γ, 0, γ, …, 0.

    Attributes
    ----------
    time, stress, strain : ndarray
        Every report: time (τ), σ_xy (K/σ², positive in compression) and the strain then.
    gamma : float
    half_period : float
        τ spent at each strain.
    modulus, error : float
        G at this switching period and its one-standard-deviation uncertainty, K/σ².
    relaxation_time, relaxation : ndarray
        The stress relaxation modulus G(t) = -⟨Δσ_xy(t)⟩/Δγ, averaged over every switch
        (time since the switch, τ; modulus, K/σ²): for a solid it settles at G, for a
        fluid it decays to 0 within its Maxwell time.
    relaxation_error : ndarray
        Its standard error over the switches.
    affine : float
        G(t) at the first report after a switch (K/σ²).
    switches : int
    """

    time: np.ndarray
    stress: np.ndarray
    strain: np.ndarray
    gamma: float
    half_period: float
    modulus: float
    error: float
    relaxation_time: np.ndarray
    relaxation: np.ndarray
    relaxation_error: np.ndarray
    affine: float
    switches: int


def square_strain(simulation, packing, gamma, *, half_period, cycles, interval, settle=0,
                  law=None):
    """G by a square-wave strain: a lock-in version of the step strain.

    A fluctuating state's σ_xy noise can swamp the jump γG of one step.  Here the strain
    is switched 0 → γ → 0 → … ``cycles`` times (2 ``cycles`` + 1 half-periods, starting
    and ending at 0), and the mean σ_xy of each half-period (its first ``settle`` steps
    left out) is fitted by least squares as

        h_i = a + b t_i - G γ s_i,      s_i = 1 when strained, 0 when not,

    so a slow drift of the state (it heats by ½ G_∞ γ² V at every switch) drops out.  The
    error of G is the least-squares standard error with the residual scatter, inflated by
    √(n/n_eff) for the lag-1 autocorrelation of the residuals
    (:func:`~openmm_granular.fits.effective_samples`: half-periods shorter than the
    slowest stress fluctuations leave neighbouring means correlated).  G is the modulus at the switching period: a solid's static modulus
    when the half-period exceeds its transients, 0 for a fluid whose Maxwell time is
    shorter than the half-period.

    Parameters
    ----------
    simulation : openmm.app.Simulation
        Of ``packing`` (fully periodic, unsheared), at any state.
    packing : Packing
    gamma : float
        Strain amplitude, within OpenMM's reduced box form (:func:`check_shear`).
    half_period : int
        Steps at each strain (a multiple of ``interval``).
    cycles : int
        Strained half-periods (>= 2).
    interval : int
        Steps between stress reports.
    settle : int
        Steps after each switch left out of the half-period means.
    law : ContactLaw, optional
        Default: read from the simulation's system.

    Returns
    -------
    SquareStrain
    """
    from .forces import contact_law

    gamma = _check_box(packing, gamma)
    _check_steps(half_period=half_period, interval=interval)
    if int(cycles) != cycles or cycles < 2:
        raise ValueError(f"cycles={cycles!r} must be an integer >= 2")
    if half_period % interval:
        raise ValueError(f"half_period={half_period} must be a multiple of interval={interval}")
    if not 0 <= settle < half_period - interval:
        raise ValueError(f"settle={settle} must be in [0, half_period - interval = "
                         f"{half_period - interval}) steps")
    law = law or contact_law(simulation.system)
    record = _recorder(simulation, packing, law, interval)
    dt = simulation.integrator.getStepSize()._value
    strains = [gamma * (i % 2) for i in range(2 * int(cycles) + 1)]
    times, stresses = [], []
    previous = 0.0
    for strain in strains:
        if strain != previous:
            _shear_box(simulation, packing, previous, strain)
            previous = strain
        t, s = record(half_period, strain)
        times.append(t)
        stresses.append(s)
    times, stresses = np.array(times), np.array(stresses)  # (halves, reports)
    keep = (np.arange(1, times.shape[1] + 1) * interval) > settle
    means = stresses[:, keep].mean(axis=1)
    s = np.array(strains) / gamma
    design = np.column_stack([np.ones_like(s), times.mean(axis=1), s])
    coef, *_ = np.linalg.lstsq(design, means, rcond=None)
    residual = means - design @ coef
    dof = len(means) - design.shape[1]
    covariance = np.linalg.inv(design.T @ design) * (residual @ residual) / max(dof, 1)
    modulus = -coef[2] / gamma
    # half-period means still correlated (slow modes): the AR(1) inflation of the error
    inflation = np.sqrt(len(residual) / effective_samples(residual))
    error = float(inflation * np.sqrt(covariance[2, 2]) / abs(gamma))
    # G(t) after each switch: the change from the mean of the half-period before
    signs = np.diff(s)  # +1 switching on, -1 off
    response = -(stresses[1:] - means[:-1, None]) / (signs[:, None] * gamma)
    since = (np.arange(1, times.shape[1] + 1) * interval) * dt
    relaxation = response.mean(axis=0)
    spread = response.std(axis=0, ddof=1) / np.sqrt(len(response))
    return SquareStrain(times.ravel(), stresses.ravel(), np.repeat(strains, times.shape[1]),
                        gamma, half_period * dt, float(modulus), error, since, relaxation,
                        spread, float(relaxation[0]), len(response))


def save_square_strain(result, path, **attrs):
    """Write a :class:`SquareStrain` to HDF5 (arrays as datasets, scalars and ``attrs`` as
    attributes); written to a temporary file and renamed, so a kill leaves no half file."""
    import os

    import h5py

    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    partial = path.with_name(path.name + ".partial")
    with h5py.File(partial, "w") as f:
        for field in fields(result):
            value = getattr(result, field.name)
            if isinstance(value, np.ndarray):
                f.create_dataset(field.name, data=value)
            else:
                f.attrs[field.name] = value
        for key, value in attrs.items():
            f.attrs[f"key_{key}"] = value
    os.replace(partial, path)
    return path


def load_square_strain(path, **attrs):
    """A :class:`SquareStrain` saved by :func:`save_square_strain` with these ``attrs``;
    None when the file is absent or was made with other ones."""
    import h5py

    path = Path(path)
    if not path.exists():
        return None
    with h5py.File(path, "r") as f:
        for key, value in attrs.items():
            have = f.attrs.get(f"key_{key}")
            if have is None or not np.array_equal(have, value):
                return None
        values = {field.name: (f[field.name][()] if field.name in f
                               else f.attrs[field.name].item()) for field in fields(SquareStrain)}
    return SquareStrain(**values)
