"""Jammed bidisperse packings at a target pressure (O'Hern et al. 2003 model, Hertz law)."""

import numpy as np
import pytest

import openmm_granular as g
from openmm_granular.engine.model.jamming import JammingError, jammed, open_x, rattlers
from openmm_granular.engine.reports.observables import stress_tensor
from openmm_granular.analysis.theory import PRESSURE_ENERGY_EXPONENT

N = 256
PRESSURES = (1e-2, 1e-3, 1e-4, 1e-5, 1e-6)


@pytest.fixture(scope="module")
def cache(tmp_path_factory):
    """A store of packings shared by the tests of this module."""
    from openmm_granular.workflow.store import Store

    return Store(tmp_path_factory.mktemp("jammed"), log=lambda message: None)


def _jammed(store, n, pressure, **options):
    from openmm_granular.workflow.products import jammed_packing

    return jammed_packing(store, n, pressure, **options)


@pytest.fixture(scope="module")
def ladder(cache):
    """One seed at every pressure of the ladder."""
    return {p: _jammed(cache, N, p, seed=1) for p in PRESSURES}


def _net_forces(packing):
    c = packing.contacts()
    law = g.ContactLaw(packing.radii, 1.0, 2.5, True)
    _, f = law.pair_terms(c)
    net = np.zeros((packing.n, 2))
    np.add.at(net, c.j, f)
    np.add.at(net, c.i, -f)
    return c, f, net


@pytest.mark.parametrize("pressure", [1e-2, 1e-4, 1e-6])
def test_pressure_on_target_and_every_grain_in_force_balance(ladder, pressure):
    p = ladder[pressure]
    c, f, net = _net_forces(p)  # recomputed independently of the minimiser (numpy, cKDTree)
    _, contact = stress_tensor(np.zeros((p.n, 2)), p.masses, c, f, np.prod(p.box))
    assert 0.5 * np.trace(contact) == pytest.approx(pressure, rel=0.02)
    tolerance = p.params["force_tolerance"] * pressure
    backbone = ~np.isin(np.arange(p.n), p.params["rattlers"])
    assert np.abs(net[backbone]).max() < tolerance
    assert p.periodic == (True, True) and p.kind == "jammed"
    # the overlaps are resolved: at P = 1e-6 they are ~1e-4 σ, forces ~1e-6
    assert p.params["mean_overlap"] > 1e3 * tolerance


def test_packing_fraction_at_marginal_pressure_is_near_jamming(ladder, cache):
    phis = [ladder[1e-6].params["phi"]] + [_jammed(cache, N, 1e-6, seed=s).params["phi"]
                                            for s in (2, 3)]
    assert 0.83 < np.mean(phis) < 0.85, phis


def _isostatic(p):
    nb = p.n - p.params["n_rattlers"]
    return 4.0 * (1.0 - 1.0 / nb)  # periodic box: N_c = d (N_b - 1)


def test_contact_number_approaches_isostatic_as_a_power_of_pressure(ladder):
    dz = np.array([ladder[p].params["contact_number"] - _isostatic(ladder[p]) for p in PRESSURES])
    assert np.all(dz > 0) and np.all(np.diff(dz) < 0)
    assert dz[-1] < 0.05  # Z → 4 as P → 0
    # the power law holds while the excess contacts N_b ΔZ / 2 are many; at N = 256 and
    # P = 1e-6 they are ~1 (measured: ΔZ = 0.742, 0.370, 0.177, 0.056, 0.008 for
    # P = 1e-2 … 1e-6, seed 1), so the fit keeps the points with at least 5
    excess = np.array([dz[k] * (N - ladder[p].params["n_rattlers"]) / 2
                       for k, p in enumerate(PRESSURES)])
    keep = excess >= 5
    assert keep.sum() >= 3
    slope = np.polyfit(np.log(np.array(PRESSURES)[keep]), np.log(dz[keep]), 1)[0]
    assert 0.25 < slope < 0.45, slope  # Hertz theory: (Z - Z_iso) ~ P^{1/3}


def test_energy_scales_as_pressure_to_the_five_thirds(ladder):
    e = [ladder[p].params["energy_per_grain"] for p in PRESSURES]
    slope = np.polyfit(np.log(PRESSURES), np.log(e), 1)[0]
    assert slope == pytest.approx(1 / PRESSURE_ENERGY_EXPONENT, abs=0.05), slope  # 5/3


def test_rattlers_are_removed_iteratively():
    # a triangle with a dangling grain, and a chain of a grain touching only the dangler
    pos = np.array([[0, 0], [0.95, 0], [0.475, 0.82], [0.475, 1.76], [0.475, 2.7]], float) + 3
    p = g.Packing(pos, np.full(5, 0.5), np.ones(5), [10, 10], (False, False))
    assert rattlers(p.contacts(), 5).tolist() == [True] * 5  # nobody keeps 3 contacts
    assert rattlers(p.contacts(), 5, minimum=2).tolist() == [False, False, False, True, True]


def test_the_store_returns_the_same_packing_and_remakes_another(cache, ladder, monkeypatch):
    from openmm_granular.workflow import products

    monkeypatch.setattr("openmm_granular.engine.model.jamming.jammed",
                        lambda *a, **k: pytest.fail("jammed again"))
    again = _jammed(cache, N, 1e-2, seed=1)  # reused: no jamming
    np.testing.assert_array_equal(again.positions, ladder[1e-2].positions)
    assert len(list(cache.root.glob("packing/*.h5"))) >= len(PRESSURES)
    assert not list(cache.root.rglob("*.partial*"))
    monkeypatch.undo()
    other = _jammed(cache, 32, 1e-2, seed=1, force_tolerance=1e-4)  # another key: made
    assert other.n == 32 and products.jammed_packing(cache, 32, 1e-2, seed=1,
                                                      force_tolerance=1e-4).n == 32


def test_open_x_gives_an_impulse_geometry_that_runs(ladder):
    p = open_x(jammed(64, 1e-3, seed=4, aspect=4.0))
    assert p.periodic == (False, True) and p.params["opened_x"]
    assert (p.positions[:, 0] - p.radii).min() == pytest.approx(1.0)
    run = g.run_impulse(p, 0.01, steps=600, platform="Reference", max_overlap=0.1)
    assert np.isfinite(run.energy_drift) and run.streams["bins"]["vx"][0][0] == pytest.approx(0.01)


@pytest.mark.parametrize("kwargs, message", [
    (dict(pressure=0.0), "pressure=0.0 must be a finite pressure > 0"),
    (dict(pressure=float("nan")), "pressure=nan"),
    (dict(n=1), "n=1 must be an integer >= 2"),
    (dict(ratio=1.0), "ratio=1.0 must be a diameter ratio > 1"),
    (dict(force_tolerance=1e-16), "force_tolerance=1e-16 is unreachable"),
    # too few grains for a valid periodic box: refused at once (n = 2 used to run 2e6
    # FIRE steps before its JammingError)
    (dict(n=2), r"n=2 grains .* narrower than twice the largest diameter .* use n >= 7"),
    (dict(n=7, pressure=0.1), r"use n >= 8"),
    (dict(n=40, aspect=10.0), r"aspect=10 .* use n >= 61"),
])
def test_bad_input(kwargs, message, monkeypatch):
    from openmm_granular.engine.model import fire

    # refused before any minimisation starts
    monkeypatch.setattr(fire.State, "minimise", lambda *a, **k: pytest.fail("minimised"))
    args = dict(n=16, pressure=1e-3) | kwargs
    with pytest.raises(g.PackingError, match=message):
        jammed(args.pop("n"), args.pop("pressure"), **args)


def test_failure_to_converge_raises_with_the_last_state():
    with pytest.raises(JammingError, match="did not reach") as info:
        jammed(64, 1e-6, seed=5, max_steps=50)
    assert info.value.state["positions"].shape == (64, 2) and "pressure" in info.value.state


def _hessian(packing):
    """The dynamical matrix of the Hertz packing (unit masses), by central differences."""
    from openmm_granular.engine.model.fire import State as _State, _forces

    state = _State(packing.positions.copy(), packing.radii, packing.box.copy(), 2.5)
    pi, pj = state._pairs(0.0)
    h = 1e-7
    columns = []
    for k in range(2 * packing.n):
        grads = []
        for sign in (1, -1):
            x = state.x.copy()
            x.flat[k] += sign * h
            f = np.zeros_like(x)
            _forces(x, state.radii, state.box, pi, pj, 2.5, f)
            grads.append(-f.ravel())
        columns.append((grads[0] - grads[1]) / (2 * h))
    return np.array(columns), state, (pi, pj)


def test_fire_step_bound_is_above_the_highest_mode():
    """The Gershgorin bound that caps FIRE's step holds the true highest frequency."""
    from openmm_granular.engine.model.fire import _max_frequency

    for pressure in (1e-6, 1e-2):
        packing = jammed(64, pressure, seed=2)
        hessian, state, (pi, pj) = _hessian(packing)
        omega_max = np.sqrt(np.linalg.eigvalsh(0.5 * (hessian + hessian.T)).max())
        bound = _max_frequency(state.x, state.radii, state.box, pi, pj, 2.5)
        assert omega_max <= bound < 3 * omega_max, (pressure, omega_max, bound)


def test_pressure_control_survives_a_rearrangement(monkeypatch):
    """A state at the right pressure but only coarsely minimised fell apart (P: 1e-6 →
    7e-8) when tightened; the search then looped on a bracket mixing two basins for 100
    iterations.  Now it tightens in place, goes back to the state above once, drops an
    inverted bracket, and finds the pressure (this seed and step cap hit exactly that)."""
    import openmm_granular.engine.model.fire as fire

    monkeypatch.setattr(fire, "STABLE_STEP", 1.0)
    packing = jammed(256, 1e-6, seed=3)
    assert abs(packing.params["measured_pressure"] / 1e-6 - 1) < 0.01
    assert packing.params["max_force"] < 1e-6 * 1e-6
    assert packing.params["iterations"] < 20
