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

The contacts of the sheared box are found in sheared coordinates (s, y) = (x - γ y, y),
where the box is rectangular: a pair closer than r_c in real space is closer than
r_c (1 + |γ|) along each sheared axis, so a cKDTree search with that (∞-norm) radius finds
them all, and the real separation is rebuilt from the sheared minimum image.

Reduced units: σ, m, K, τ; stresses and G in K/σ².
"""

from __future__ import annotations

from dataclasses import dataclass

import numpy as np

from .contacts import Contacts
from .fluid import block_average
from .observables import stress_tensor
from .simulation import read_state

__all__ = ["check_shear", "sheared_contacts", "shear_stress", "StepStrain", "step_strain"]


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


def step_strain(simulation, packing, gamma, *, before, after, interval, law=None,
                settle=0, blocks=5):
    """Record σ_xy, shear the box by γ, record again; G from the jump.

    Parameters
    ----------
    simulation : openmm.app.Simulation
        Of ``packing`` (fully periodic), at any state (e.g. the fluctuating state).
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
    import openmm

    from .forces import contact_law

    if not all(packing.periodic):
        raise ValueError("a step strain through the box needs a packing periodic in x and y")
    gamma = check_shear(packing.box, gamma)
    for name, value in (("before", before), ("after", after), ("interval", interval)):
        if int(value) != value or value < 1:
            raise ValueError(f"{name}={value!r} must be a number of steps >= 1")
    if settle >= after:
        raise ValueError(f"settle={settle} must be shorter than after={after} steps")
    law = law or contact_law(simulation.system)
    box = packing.box

    def record(steps, shear):
        times, values = [], []
        for _ in range(steps // interval):
            simulation.step(interval)
            s = read_state(simulation)
            times.append(s.time)
            values.append(shear_stress(s.positions, s.velocities, packing.masses,
                                       packing.radii, box, shear, law))
        return np.array(times), np.array(values)

    t0, s0 = record(before, 0.0)
    context = simulation.context
    state = context.getState(getPositions=True)
    a, b, c = state.getPeriodicBoxVectors(asNumpy=True)
    x = state.getPositions(asNumpy=True).value_in_unit(openmm.unit.nanometer).copy()
    x[:, 0] += gamma * x[:, 1]
    strain_time = float(t0[-1]) if t0.size else 0.0
    context.setPeriodicBoxVectors(a, openmm.Vec3(gamma * box[1], box[1], 0.0), c)
    context.setPositions(x)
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
