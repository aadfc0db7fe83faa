"""Jammed amorphous packings at a target pressure: FIRE minimisation with pressure control.

The standard model of jamming (O'Hern et al. 2003): a 50:50 bidisperse mixture of disks
with diameter ratio 1.4 (mean diameter 1), the one-sided Hertz law of
:mod:`openmm_granular.forces`, a periodic box.  From random positions, the energy is
minimised with FIRE 2.0 (Guénolé et al. 2020) in double precision; the packing fraction φ
is then adjusted (secant on P^{1/(α-1)}, which is linear in φ - φ_J near jamming, with a
bisection safeguard), each time rescaling the box affinely and minimising again, until the
virial pressure is within ``pressure_tolerance`` of the target and every grain's net force
is below the force tolerance.

FIRE's largest step is capped at 1.5/ω_max, ω_max the Gershgorin bound on the highest
normal-mode frequency, renewed with each neighbour list (:data:`STABLE_STEP`): FIRE 2.0's
own cap (10 dt_0) let the stiffest modes of a packing near jamming grow until FIRE reset,
over and over.  With the cap, N = 4000 at P = 1e-6 jams to 1e-6 P σ in ~25 s on 2 cores
(before: no convergence in 2e6 FIRE steps per minimisation, 25 min), N = 1000 in ~3 s
(before: 69 s); ``python benchmarks/bench_jamming.py --compare``.

Force tolerance: ``force_tolerance`` × P σ, with P σ the typical contact force of a
packing at pressure P (in 2D, f ~ P σ).  The default 1e-6 leaves every net force a
millionth of a contact force: at P = 1e-6 that is 1e-12 K/σ, far below the forces
(~1e-6) and overlaps (~1e-4) the issue asks to resolve, and far above the double-precision
floor (~1e-16 relative to a contact force times √(contacts)).

The force loop is compiled with numba over a Verlet neighbour list from scipy's cKDTree
(rebuilt when a grain has moved half the skin): measured here (``benchmarks/
bench_jamming.py --loop``) at 19 µs per force evaluation for N = 256 and 260 µs for
N = 4000, against 213 and 2480 µs for the same pairs in vectorised numpy (11× and 9.5×).
OpenMM would add a Context round trip per FIRE step.

Reduced units throughout: σ (mean diameter), m, K; pressure in K/σ² (2D).

References
----------
C. S. O'Hern, L. E. Silbert, A. J. Liu, S. R. Nagel, Phys. Rev. E 68, 011306 (2003),
doi:10.1103/PhysRevE.68.011306.
E. Bitzek, P. Koskinen, F. Gähler, M. Moseler, P. Gumbsch, Phys. Rev. Lett. 97, 170201
(2006), doi:10.1103/PhysRevLett.97.170201.
J. Guénolé, W. G. Nöhring, A. Vaid, F. Houllé, Z. Xie, A. Prakash, E. Bitzek, Comput.
Mater. Sci. 175, 109584 (2020), doi:10.1016/j.commatsci.2020.109584.
"""

from __future__ import annotations

from dataclasses import dataclass

import numba
import numpy as np
from tqdm.auto import tqdm

from .contacts import _candidate_pairs, find_contacts
from .forces import HERTZ_ALPHA
from .packing import Packing, PackingError

__all__ = ["jammed", "rattlers", "open_x", "JammingError", "bidisperse_radii"]

#: Default force tolerance, in units of the typical contact force P σ.
FORCE_TOLERANCE = 1e-6

#: Force tolerance of the minimisations that only steer φ, in units of P σ with P the
#: larger of the target and the state's own pressure: their pressure is then accurate to
#: ~1e-3, plenty to choose the next φ (measured: 30 % fewer force evaluations than 1e-4
#: over five N = 256 packings at P = 1e-6).
COARSE_FORCE_TOLERANCE = 1e-3

#: Smallest reachable force tolerance in double precision (relative to P σ).
MIN_FORCE_TOLERANCE = 1e-11

#: FIRE 2.0 parameters (Guénolé et al. 2020, Table 1).
FIRE = dict(n_delay=5, f_inc=1.1, f_dec=0.5, a_start=0.25, f_a=0.99, dt_max_factor=10.0,
            dt_min_factor=0.02)

#: Largest FIRE step times ω_max, the Gershgorin bound on the packing's highest normal-mode
#: frequency (semi-implicit Euler is stable for ω Δt < 2; the bound is above the true
#: ω_max, tested).  FIRE's own cap, 10 dt_0 with dt_0 = 0.1/ω at the typical overlap, is
#: ~4/ω_max in a packing at P = 1e-6 (grains with 5-6 contacts at the larger overlaps): the
#: stiffest modes then grow until FIRE resets, over and over.  Measured on one N = 1000
#: (aspect 10) state, the last decade of the force tolerance (1e-9 → 1e-10 K/σ) took
#: 339 803 FIRE steps with FIRE's cap alone, 6500 with 1.0/ω_max, 4820 with 1.5, 4568
#: with 2.0 and 338 533 with 3.0; over 33 packings (N = 256 and 1000, P = 1e-6 and 0.1)
#: 1.5 needed 0.7-0.8 of 1.0's force evaluations (measured with a numba copy of this bound;
#: the vectorised one sums in another order, so FIRE's path and the counts differ slightly).
STABLE_STEP = 1.5


class JammingError(RuntimeError):
    """A preparation that did not converge; ``state`` holds its last packing and numbers."""

    def __init__(self, message, state):
        super().__init__(message)
        self.state = state


def bidisperse_radii(n, ratio=1.4, *, rng):
    """Radii of a 50:50 bidisperse mixture with mean diameter 1, in random order.

    Parameters
    ----------
    n : int
        Number of grains (n//2 small, the rest large).
    ratio : float
        Diameter ratio large/small (> 1).
    rng : numpy.random.Generator

    Returns
    -------
    ndarray, shape (n,)
        Radii, in σ: small d = 2/(1 + ratio), large d = ratio · small.
    """
    small = 2.0 / (1.0 + ratio)
    diameters = np.where(np.arange(n) < n // 2, small, ratio * small)
    return 0.5 * rng.permutation(diameters)


@numba.njit(cache=True)
def _forces(x, radii, box, pi, pj, alpha, f):
    """Hertz forces (K = 1) on every grain; returns energy, virial Σ r·f, contacts."""
    f[:] = 0.0
    energy = 0.0
    virial = 0.0
    contacts = 0
    for p in range(pi.shape[0]):
        i = pi[p]
        j = pj[p]
        dx = x[j, 0] - x[i, 0]
        dy = x[j, 1] - x[i, 1]
        dx -= box[0] * np.rint(dx / box[0])
        dy -= box[1] * np.rint(dy / box[1])
        s = radii[i] + radii[j]
        r2 = dx * dx + dy * dy
        if r2 < s * s:
            r = np.sqrt(r2)
            d = 1.0 - r / s
            if alpha == 2.5:  # d > 0 here: no derivative at contact to worry about
                root = np.sqrt(d)
                energy += d * d * root
                mag = 2.5 / s * d * root
            elif alpha == 2.0:
                energy += d * d
                mag = 2.0 / s * d
            else:
                energy += d**alpha
                mag = alpha / s * d ** (alpha - 1.0)
            fx = mag * dx / r
            fy = mag * dy / r
            f[j, 0] += fx
            f[j, 1] += fy
            f[i, 0] -= fx
            f[i, 1] -= fy
            virial += mag * r
            contacts += 1
    return energy, virial, contacts


def _max_frequency(x, radii, box, pi, pj, alpha):
    """Gershgorin bound on the highest normal-mode frequency (unit masses, K = 1).

    λ_max ≤ max_i 2.414 Σ_j (k_ij + t_ij), with k = α(α-1) d^(α-2)/σ² the normal and
    t = |f|/r the tangential stiffness of contact ij (2.414 = 1 + √2 bounds a row of the
    2 × 2 blocks); 0 if nothing touches.  Vectorised over the neighbour list (it is renewed
    with the list, not every step).
    """
    d = x[pj] - x[pi]
    d -= box * np.rint(d / box)
    r = np.sqrt((d**2).sum(1))
    s = radii[pi] + radii[pj]
    touching = r < s
    r, s, strain = r[touching], s[touching], 1.0 - r[touching] / s[touching]
    pair = (alpha * (alpha - 1.0) / s**2 * strain ** (alpha - 2.0)
            + alpha / s * strain ** (alpha - 1.0) / r)
    n = len(radii)
    stiffness = (np.bincount(pi[touching], pair, minlength=n)
                 + np.bincount(pj[touching], pair, minlength=n))
    return float(np.sqrt((1.0 + np.sqrt(2.0)) * stiffness.max())) if n > 0 else 0.0


@numba.njit(cache=True)
def _fire(x, v, radii, box, pi, pj, alpha, ftol, frel, state, x_ref, half_skin, max_steps,
          n_delay, f_inc, f_dec, a_start, f_a, dt_max, dt_min):
    """FIRE 2.0 (semi-implicit Euler, unit masses) until converged, out of skin or budget.

    Converged: max |F| < max(ftol, frel · P), P the current virial pressure.  ``state`` =
    [dt, a, n_positive, steps_done] is carried between calls.  Returns 0 if converged,
    1 if the neighbour list must be rebuilt, 2 if ``max_steps`` ran out.
    """
    n = x.shape[0]
    f = np.zeros_like(x)
    area2 = 2.0 * box[0] * box[1]
    virial = _forces(x, radii, box, pi, pj, alpha, f)[1]
    dt, a, npos = state[0], state[1], state[2]
    for step in range(max_steps):
        fmax2 = 0.0
        for i in range(n):
            q = f[i, 0] * f[i, 0] + f[i, 1] * f[i, 1]
            if q > fmax2:
                fmax2 = q
        tol = max(ftol, frel * virial / area2)
        if fmax2 < tol * tol:
            state[0], state[1], state[2] = dt, a, npos
            state[3] += step
            return 0
        power = 0.0
        for i in range(n):
            power += f[i, 0] * v[i, 0] + f[i, 1] * v[i, 1]
        if power > 0:
            npos += 1
            if npos > n_delay:
                dt = min(dt * f_inc, dt_max)
                a *= f_a
        else:
            npos = 0
            dt = max(dt * f_dec, dt_min)
            a = a_start
            for i in range(n):
                x[i, 0] -= 0.5 * dt * v[i, 0]
                x[i, 1] -= 0.5 * dt * v[i, 1]
                v[i, 0] = 0.0
                v[i, 1] = 0.0
        vnorm = 0.0
        fnorm = 0.0
        for i in range(n):
            v[i, 0] += dt * f[i, 0]
            v[i, 1] += dt * f[i, 1]
            vnorm += v[i, 0] * v[i, 0] + v[i, 1] * v[i, 1]
            fnorm += f[i, 0] * f[i, 0] + f[i, 1] * f[i, 1]
        scale = a * np.sqrt(vnorm / fnorm) if fnorm > 0 else 0.0
        moved = 0.0
        for i in range(n):
            v[i, 0] = (1.0 - a) * v[i, 0] + scale * f[i, 0]
            v[i, 1] = (1.0 - a) * v[i, 1] + scale * f[i, 1]
            x[i, 0] += dt * v[i, 0]
            x[i, 1] += dt * v[i, 1]
            dx = x[i, 0] - x_ref[i, 0]
            dy = x[i, 1] - x_ref[i, 1]
            if dx * dx + dy * dy > moved:
                moved = dx * dx + dy * dy
        virial = _forces(x, radii, box, pi, pj, alpha, f)[1]
        if moved > half_skin * half_skin:
            state[0], state[1], state[2] = dt, a, npos
            state[3] += step + 1
            return 1
    state[0], state[1], state[2] = dt, a, npos
    state[3] += max_steps
    return 2


@dataclass
class _State:
    """The packing being prepared."""

    x: np.ndarray
    radii: np.ndarray
    box: np.ndarray
    alpha: float
    force_evaluations: int = 0

    @property
    def phi(self):
        return float(np.pi * np.sum(self.radii**2) / np.prod(self.box))

    def measure(self):
        """Energy per grain, pressure, max net force, contacts (one force evaluation)."""
        pi, pj = self._pairs(0.0)
        f = np.zeros_like(self.x)
        energy, virial, contacts = _forces(self.x, self.radii, self.box, pi, pj, self.alpha, f)
        self.force_evaluations += 1
        return dict(energy=energy / len(self.radii), pressure=virial / (2.0 * np.prod(self.box)),
                    max_force=float(np.sqrt((f**2).sum(1)).max()), contacts=contacts)

    def _pairs(self, skin):
        i, j = _candidate_pairs(self.x, self.box, (True, True), 2.0 * self.radii.max() + skin)
        return i.astype(np.int64), j.astype(np.int64)

    def rescale(self, phi):
        """Change the packing fraction by an affine scaling of box and positions."""
        s = np.sqrt(self.phi / phi)
        self.x *= s
        self.box = self.box * s

    def minimise(self, ftol, max_steps, frel=0.0):
        """FIRE 2.0 to max |F| < max(ftol, frel P); returns True when converged."""
        dt0 = 0.1 * _vibration_time(self)
        state = np.array([dt0, FIRE["a_start"], 0.0, 0.0])
        v = np.zeros_like(self.x)
        skin = 0.1 * 2.0 * self.radii.min()
        done = 0
        while done < max_steps:
            pi, pj = self._pairs(skin)
            # FIRE's cap, and the stability of the stiffest mode (its overlaps change, so
            # the bound is renewed with the neighbour list)
            dt_max = FIRE["dt_max_factor"] * dt0
            omega = _max_frequency(self.x, self.radii, self.box, pi, pj, self.alpha)
            if omega > 0:
                dt_max = max(min(dt_max, STABLE_STEP / omega), FIRE["dt_min_factor"] * dt0)
            state[0] = min(state[0], dt_max)
            code = _fire(self.x, v, self.radii, self.box, pi, pj, self.alpha, ftol, frel, state,
                         self.x.copy(), 0.5 * skin, max_steps - done, FIRE["n_delay"],
                         FIRE["f_inc"], FIRE["f_dec"], FIRE["a_start"], FIRE["f_a"],
                         dt_max, FIRE["dt_min_factor"] * dt0)
            done = int(state[3])
            if code == 0:
                break
        self.force_evaluations += done
        return code == 0


def _vibration_time(state):
    """1/ω of a contact at the packing's typical overlap (or 1e-4 σ if none)."""
    pressure = max(state.measure()["pressure"], 0.0)
    strain = max((pressure / state.alpha) ** (1.0 / (state.alpha - 1.0)), 1e-4)
    stiffness = state.alpha * (state.alpha - 1.0) * strain ** (state.alpha - 2.0)
    return 1.0 / np.sqrt(stiffness)


def rattlers(contacts, n, *, minimum=3):
    """Grains with fewer than ``minimum`` contacts, removed iteratively.

    Parameters
    ----------
    contacts : Contacts
        Pairs with positive overlap.
    n : int
        Number of grains.
    minimum : int
        d + 1 = 3 in 2D.

    Returns
    -------
    ndarray of bool, shape (n,)
        True for rattlers.
    """
    touching = contacts.overlap > 0
    i, j = contacts.i[touching], contacts.j[touching]
    rattler = np.zeros(n, bool)
    while True:
        keep = ~rattler[i] & ~rattler[j]
        z = np.bincount(i[keep], minlength=n) + np.bincount(j[keep], minlength=n)
        new = ~rattler & (z < minimum)
        if not new.any():
            return rattler
        rattler |= new


def _check(n, pressure, ratio, alpha, aspect, force_tolerance, pressure_tolerance):
    if int(n) != n or n < 2:
        raise PackingError(f"n={n!r} must be an integer >= 2")
    if not (np.isfinite(pressure) and pressure > 0):
        raise PackingError(f"pressure={pressure!r} must be a finite pressure > 0 (in K/σ²)")
    if not (np.isfinite(ratio) and ratio > 1):
        raise PackingError(f"ratio={ratio!r} must be a diameter ratio > 1 (1.4 is standard)")
    if not (np.isfinite(alpha) and alpha >= 2):
        raise PackingError(f"alpha={alpha!r} must be >= 2 (5/2 Hertz, 2 harmonic)")
    if not (np.isfinite(aspect) and aspect > 0):
        raise PackingError(f"aspect={aspect!r} must be a box aspect ratio L_x/L_y > 0")
    if not (np.isfinite(force_tolerance) and force_tolerance >= MIN_FORCE_TOLERANCE):
        raise PackingError(
            f"force_tolerance={force_tolerance!r} is unreachable in double precision; use "
            f">= {MIN_FORCE_TOLERANCE:g} (in units of the contact force P σ)")
    if not (np.isfinite(pressure_tolerance) and 0 < pressure_tolerance < 1):
        raise PackingError(f"pressure_tolerance={pressure_tolerance!r} must be in (0, 1)")


def jammed(n, pressure, *, ratio=1.4, alpha=HERTZ_ALPHA, aspect=1.0, seed=None,
           force_tolerance=FORCE_TOLERANCE, pressure_tolerance=0.01, initial_phi=0.9,
           max_iterations=100, max_steps=2_000_000, progress=False):
    """A jammed bidisperse packing in a periodic box at a target virial pressure.

    Parameters
    ----------
    n : int
        Number of grains (≥ 2).
    pressure : float
        Target virial pressure P, in K/σ² (e.g. 1e-6 marginal, 1e-1 compressed).
    ratio : float
        Diameter ratio of the 50:50 mixture (default 1.4); mean diameter 1.
    alpha : float
        Contact exponent (5/2 Hertz, 2 harmonic); K = 1.
    aspect : float
        Box aspect ratio L_x/L_y (impulse runs want long boxes, e.g. 10).
    seed : int, optional
        Seed of radii order and initial positions; drawn and recorded if None.
    force_tolerance : float
        Largest net force on any grain at the end, in units of P σ (default 1e-6).
    pressure_tolerance : float
        Largest |P/P_target - 1| accepted (default 0.01, inside the 2 % asked for).
    initial_phi : float
        Packing fraction of the random start (above jamming, default 0.9).
    max_iterations : int
        Pressure-control iterations before giving up.
    max_steps : int
        FIRE steps per minimisation before giving up.
    progress : bool
        Show φ, P and the max force as the preparation goes.

    Returns
    -------
    Packing
        ``kind="jammed"``; ``params`` holds φ, pressure, energy per grain, residual force,
        contact number Z of the backbone, number of rattlers and force evaluations;
        ``params["rattlers"]`` lists the rattler indices.

    Raises
    ------
    JammingError
        If it does not converge; ``exc.state`` holds the last packing and its numbers.
    """
    _check(n, pressure, ratio, alpha, aspect, force_tolerance, pressure_tolerance)
    n = int(n)
    if seed is None:
        seed = int(np.random.SeedSequence().entropy % (2**63))
    key = dict(n=n, pressure=float(pressure), ratio=float(ratio), alpha=float(alpha),
               aspect=float(aspect), seed=int(seed), force_tolerance=float(force_tolerance),
               pressure_tolerance=float(pressure_tolerance), initial_phi=float(initial_phi))
    rng = np.random.default_rng(seed)
    radii = bidisperse_radii(n, ratio, rng=rng)
    area = np.pi * np.sum(radii**2) / initial_phi
    box = np.array([np.sqrt(area * aspect), np.sqrt(area / aspect)])
    state = _State(rng.random((n, 2)) * box, radii, box, float(alpha))
    ftol = force_tolerance * pressure
    exponent = 1.0 / (alpha - 1.0)  # P^{1/(α-1)} is linear in φ - φ_J
    history = []
    above = None  # (x, box, φ, P) of the jammed state closest above the target
    current = (initial_phi, np.inf)
    bar = tqdm(total=max_iterations, disable=None if progress else True, desc="jamming",
               unit="iter")
    try:
        tighten = False  # minimise the next state at the full tolerance, whatever its pressure
        for iteration in range(max_iterations):
            # NOTE: a coarser tolerance while the pressure is far from the target (those
            # states only steer φ), the full one once it is close; the result has the full
            close = tighten or (bool(history)
                                and abs(history[-1][1] / pressure - 1.0) < 10 * pressure_tolerance)
            tighten = False
            tol = ftol if close else max(ftol, COARSE_FORCE_TOLERANCE * pressure)
            converged = state.minimise(tol, max_steps, 0.0 if close else COARSE_FORCE_TOLERANCE)
            m = state.measure()
            phi = state.phi
            history.append((phi, m["pressure"]))
            bar.update(1)
            bar.set_postfix(phi=f"{phi:.5f}", P=f"{m['pressure']:.3g}",
                            Fmax=f"{m['max_force']:.2g}")
            if not converged:
                raise JammingError(
                    f"FIRE did not reach max|F| < {tol:.3g} in {max_steps} steps at φ = "
                    f"{phi:.5f} (max|F| = {m['max_force']:.3g})", _summary(state, m, history))
            error = m["pressure"] / pressure - 1.0
            if abs(error) < pressure_tolerance:
                if tol == ftol:
                    return _packing(state, m, key, history)
                # the right pressure at the coarse tolerance: tighten at this φ first (a
                # step from a state that is not yet a minimum can set off a rearrangement)
                tighten = True
                continue
            current = (phi, m["pressure"])
            if m["pressure"] > pressure and (above is None or m["pressure"] < above[3]):
                above = (state.x.copy(), state.box.copy(), phi, m["pressure"])
            elif m["pressure"] < 0.5 * pressure and above is not None:
                # far undershoot (often unjammed): go back to the closest jammed state above
                # the target, so that φ keeps moving within one basin instead of re-jamming;
                # it is minimised again at the full tolerance before the next step (once:
                # if it too falls apart, the search goes on from where it fell)
                state.x, state.box = above[0].copy(), above[1].copy()
                above = None
                tighten = True
                continue
            state.rescale(_next_phi(history, pressure, exponent, current))
        raise JammingError(
            f"pressure control did not reach P = {pressure:g} ± {pressure_tolerance:.0%} in "
            f"{max_iterations} iterations (last φ = {state.phi:.6f}, P = {m['pressure']:.4g})",
            _summary(state, m, history))
    finally:
        bar.close()


def _next_phi(history, target, exponent, current):
    """The next packing fraction: a step along y = P^{1/(α-1)} ∝ φ - φ_J, in the bracket.

    φ_J of the current basin is estimated by a secant through the current state and the
    latest other jammed state (O'Hern's φ_J ≈ 0.84 until there is one); the step aims at
    the target but changes y by at most a factor 5, so that a decompression rarely
    crosses φ_J; the result is kept inside the bracket of states known to lie below and
    above the target (bisection otherwise).

    Parameters
    ----------
    history : list of (φ, P)
        Every minimised state so far.
    target : float
        Target pressure.
    exponent : float
        1/(α - 1).
    current : tuple
        (φ, P) of the state the next one is scaled from.
    """
    y_t = target**exponent
    points = [(phi, max(p, 0.0) ** exponent) for phi, p in history]
    low = max((phi for phi, y in points if y < y_t), default=None)
    high = min((phi for phi, y in points if y > y_t), default=None)
    phi, y = current[0], max(current[1], 0.0) ** exponent
    if y > 0:
        previous = next((pt for pt in reversed(points)
                         if pt[1] > 0 and abs(pt[0] - phi) > 1e-12 and pt[1] != y), None)
        phi_j = (phi - y * (phi - previous[0]) / (y - previous[1]) if previous is not None
                 else 0.84)
        phi_j = min(phi_j, phi - 1e-6)
        guess = phi_j + (phi - phi_j) * min(max(y_t / y, 0.2), 5.0)
    else:  # unjammed and nothing jammed to go back to: compress
        guess = phi * 1.01
    if low is not None and high is not None and low >= high:
        # a state below the target at a larger φ than one above it: the history holds
        # states of different basins (a rearrangement), and no bracket can be drawn
        low = high = None
    if low is not None and high is not None and not low < guess < high:
        guess = 0.5 * (low + high)
    elif low is not None and guess <= low:
        guess = 0.5 * (low + phi) if phi > low else low * 1.005
    elif high is not None and guess >= high:
        guess = 0.5 * (high + phi) if phi < high else high * 0.995
    return guess


def _summary(state, m, history):
    return dict(positions=state.x.copy(), radii=state.radii, box=state.box.copy(),
                phi=state.phi, history=list(history), force_evaluations=state.force_evaluations, **m)


def _packing(state, m, key, history):
    x = np.mod(state.x, state.box)
    x = np.where(x >= state.box, 0.0, x)
    contacts = find_contacts(x, state.radii, state.box, (True, True))
    rattler = rattlers(contacts, len(state.radii))
    touching = (contacts.overlap > 0) & ~rattler[contacts.i] & ~rattler[contacts.j]
    backbone = int((~rattler).sum())
    z = 2.0 * touching.sum() / backbone if backbone else 0.0
    params = dict(key, phi=state.phi, measured_pressure=m["pressure"],
                  energy_per_grain=m["energy"], max_force=m["max_force"],
                  contact_number=z, n_rattlers=int(rattler.sum()),
                  rattlers=np.flatnonzero(rattler).tolist(),
                  force_evaluations=int(state.force_evaluations),
                  iterations=len(history), mean_overlap=float(contacts.overlap[touching].mean())
                  if touching.any() else 0.0)
    return Packing(x, state.radii, np.ones(len(state.radii)), state.box, (True, True),
                   "jammed", params, key["seed"])


def open_x(packing, *, room=(1.0, 10.0)):
    """Cut a periodic packing open in x, for an impulse on its leftmost bin.

    The grains keep their positions (unwrapped into one period); contacts across the
    x boundary are cut, leaving two free surfaces, and the domain gets empty ``room`` (σ)
    left and right.  Masses are kept.  A packing at pressure P then relaxes at its free
    surfaces with forces ~P σ, slow against an impulse whose forces are
    ~(U_p^{4/5})^{3/2} ≫ P; this is the geometry the protocols use for jammed packings
    (the alternative, keeping the box periodic and stopping before the front wraps,
    works with :func:`openmm_granular.run_impulse` unchanged).

    Parameters
    ----------
    packing : Packing
        Periodic in x.
    room : tuple of float
        Empty space left and right, in σ.

    Returns
    -------
    Packing
        Open in x, periodic in y; ``kind`` is kept, ``params["opened_x"] = True``.
    """
    if not packing.periodic[0]:
        raise PackingError("open_x needs a packing periodic in x")
    left, right = room
    x = np.mod(packing.positions[:, 0], packing.box[0])
    shift = left - (x - packing.radii).min()
    positions = np.column_stack([x + shift, packing.positions[:, 1]])
    lx = float((positions[:, 0] + packing.radii).max() + right)
    return Packing(positions, packing.radii, packing.masses, [lx, packing.box[1]],
                   (False, packing.periodic[1]), packing.kind,
                   dict(packing.params, opened_x=True, room=[float(left), float(right)]),
                   packing.seed)
