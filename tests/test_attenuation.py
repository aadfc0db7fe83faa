"""Attenuation analysis: synthetic decaying pulses, and a real strong-disorder study."""

import math
import warnings

import numpy as np
import pytest

import openmm_granular as g
from openmm_granular.analysis.attenuation import analyse, profile
from openmm_granular.engine.model.lattices import LAYER_SPACING, grain_spacing, lanes
from openmm_granular.paper.claims import verdict
from openmm_granular.paper.study import Case, run_case
from openmm_granular.analysis.theory import ratio_variance


def _decaying_pulse(rate=0.01, speed=1.0, n_bins=300, duration=220.0):
    """A cos⁴ pulse a few bins wide moving at ``speed`` with amplitude e^{-rate (c - 10)}."""
    x = np.arange(0.5, n_bins)
    time = np.linspace(0, duration, 2201)
    center = 10 + speed * time[:, None]
    kappa = np.sqrt(10) / 5
    shape = np.where(np.abs(kappa * (x - center)) < np.pi / 2,
                     np.cos(kappa * (x - center)) ** 4, 0.0)
    return x, time, np.exp(-rate * (center - 10)) * shape


def test_profile_recovers_a_known_exponential_decay_and_arrival():
    x, time, vx = _decaying_pulse()
    p = profile(x, time, vx, spacing=1.0, last_grain=250.0)
    u = p.usable
    # the fit domain stops 10 grains before the front's last position (x ≈ 230) ...
    assert p.distance[u].max() <= p.front_distance[-1] - 10 + 1e-9
    assert p.distance[u].min() >= 10
    a = analyse(p.distance[u], p.amplitude[u], p.arrival[u])
    assert a.regimes.model == "exponential"
    assert a.exponential.value == pytest.approx(0.01, rel=0.02)
    assert a.power is None and a.shock_time is None
    # the arrival time is the pulse's: t = n / speed
    np.testing.assert_allclose(p.arrival[u], p.distance[u] + 0.5 - 10, atol=0.05)  # x = n + 0.5
    # ... and before the last grain when that comes first
    short = profile(x, time, vx, spacing=1.0, last_grain=100.5)
    assert short.distance[short.usable].max() <= 90 + 1e-9


def test_given_ranges_are_used_and_shock_scaling_fitted():
    x, time, vx = _decaying_pulse()
    p = profile(x, time, vx)
    u = p.usable
    a = analyse(p.distance[u], p.amplitude[u], p.arrival[u], power_range=(50.0, 200.0))
    assert not a.automatic and a.regimes.model == "power" and a.exponential is None
    assert a.power.x_range == (50.0, 200.0)
    # constant speed, t = n - 9.5: with the origin at the impact (the paper's similarity
    # convention) the delayed start alone reads β ≈ 1.10, the shock's value; with t_0
    # free the fit finds β = 1 and the delay
    assert a.shock_time.value == pytest.approx(1.10, abs=0.02)
    assert a.shock_time_free_origin.value == pytest.approx(1.0, abs=0.01)
    assert a.shock_time_free_origin.offset == pytest.approx(-9.5, abs=0.2)


def test_profile_errors():
    x, time, vx = _decaying_pulse(n_bins=50, duration=20.0)
    with pytest.raises(ValueError, match="spacing"):
        profile(x, time, vx, spacing=0.0)
    with pytest.raises(ValueError, match="skip"):
        profile(x, time, vx, skip=(-1.0, 10.0))
    with pytest.raises(ValueError, match="empty profile"):
        profile(np.arange(5.0), time[:2], vx[:2, :5])


def test_a_front_too_short_for_the_skip_warns_and_names_it():
    """The first tutorial of jammed packings drew empty axes: its front reached 25 grains
    while the default skip leaves out 10 + 20."""
    x, time, vx = _decaying_pulse(duration=15.0)  # the front reaches about 25 grains
    with pytest.warns(UserWarning, match=r"no grain is usable: skip=\(10.0, 20.0\)"):
        p = profile(x, time, vx, last_grain=250.0)
    assert not p.usable.any()
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        assert profile(x, time, vx, skip=(5.0, 5.0), last_grain=250.0).usable.sum() > 5


def test_lanes_are_chains_of_touching_grains():
    for orientation in ("layers", "rows"):
        p = g.hexagonal(8, 4, orientation=orientation)
        steps = np.diff(p.positions[lanes(p)], axis=1)
        np.testing.assert_allclose(np.linalg.norm(steps, axis=-1), 1.0)
        assert grain_spacing(p) == (LAYER_SPACING if orientation == "layers" else 1.0)
    with pytest.raises(g.PackingError, match="hexagonal"):
        lanes(g.chain(5))


def test_verdict_both_ways():
    assert verdict(0.52, 0.03, 0.5) == "agrees"
    assert verdict(0.62, 0.03, 0.5) == "disagrees"
    assert verdict(float("nan"), 0.03, 0.5) == "inconclusive"
    assert verdict(0.62, 0.03, 0.5, tolerance=0.2) == "agrees"
    assert verdict(0.34, 0.27, 0.5, resolution=0.2) == "inconclusive"  # cannot tell 0.3 from 0.5


@pytest.fixture(scope="module")
def strong_disorder(tmp_path_factory):
    """ε = 0.4 (truncated normal masses), 120 layers of 4, two seeds (~20 s)."""
    out = tmp_path_factory.mktemp("study")

    def make(seed):
        return g.hexagonal(120, 4, mass_disorder=0.4, mass_distribution="truncated",
                           seed=seed, room=(30.0, 20.0))

    duration = 1.6 * g.engine.model.impulse.crossing_time(make(0), 0.01)
    case = Case("layers-eps0.4", make, 0.01, (0, 1), duration=duration, interval=100,
                platform="CPU", parameters=dict(epsilon=0.4))
    summary, profiles = run_case(case, out)
    return case, out, summary, profiles


def test_strong_disorder_study_decays_faster_than_its_own_noise(strong_disorder):
    case, out, s, profiles = strong_disorder
    assert len(profiles) == 2 and s["parameters"]["n"] == 480
    assert s["max_overlap"] < 0.05 and s["energy_drift"] < 1e-3
    a = np.array(s["amplitude"])
    assert a[-1] < 0.6 * a[0]  # the wave loses much of its amplitude within 100 layers
    exp = s["fits"]["exponential"] or s["fits"]["power"]
    assert math.isfinite(exp["value"]) and exp["error"] > 0
    assert exp["error"] >= exp["fit_error"] and len(exp["per_seed"]) == 2
    e = s["energy"]
    assert e["mean"][0] == 1.0 and e["rate"]["value"] > 0
    # the collision model on the same masses is computed and compared, whatever the ratio
    assert e["model_rate"] > 0 and math.isfinite(e["ratio_to_model"])
    paths = np.concatenate([p.masses[lanes(p)] for p in (case.make(0), case.make(1))])
    assert e["ratio_variance"] == pytest.approx(ratio_variance(paths), rel=1e-12)
    # at strong disorder ε_A² ≈ 2ε² fails: ratios m_{i+1}/m_i of light grains are large
    assert e["ratio_variance"] > 2 * s["mass_std"] ** 2
    assert set(s["verdicts"]) >= {"power_exponent", "shock_time_exponent"}


def test_study_reuses_complete_runs_and_redoes_changed_ones(strong_disorder):
    case, out, s, _ = strong_disorder
    files = sorted(out.glob("run/*.h5"))  # the store of the runs: <label>-<key>.h5
    assert [f.name[:len("layers-eps0.4-seed0")] for f in files] == ["layers-eps0.4-seed0",
                                                                   "layers-eps0.4-seed1"]
    assert [str(f) for f in files] == sorted(s["runs"])
    stamps = [f.stat().st_mtime_ns for f in files]
    again, _ = run_case(case, out)
    assert [f.stat().st_mtime_ns for f in files] == stamps  # nothing recomputed
    assert again["amplitude"] == s["amplitude"] and again["runs"] == s["runs"]
    import dataclasses

    longer = dataclasses.replace(case, seeds=(0,), duration=case.duration + 5.0)
    redone, _ = run_case(longer, out)
    assert redone["runs"][0] not in s["runs"]  # a different duration is a new run ...
    assert [f.stat().st_mtime_ns for f in files] == stamps  # ... beside the old ones
    assert len(list(out.glob("run/*.h5"))) == 3


def test_a_seed_whose_packing_cannot_be_prepared_is_left_out_and_recorded(tmp_path):
    from openmm_granular.engine.model.jamming import JammingError

    def make(seed):
        if seed == 1:
            raise JammingError("FIRE did not converge (a test)", None)
        return g.hexagonal(60, 3, mass_disorder=0.1, seed=seed, room=(30.0, 20.0))

    case = Case("flaky", make, 0.01, (0, 1), duration=g.engine.model.impulse.crossing_time(make(0), 0.01),
                interval=100, platform="CPU")
    with pytest.warns(UserWarning, match="seed 1 left out"):
        summary, profiles = run_case(case, tmp_path)
    assert summary["parameters"]["seeds"] == [0] and len(profiles) == 1
    assert "did not converge" in summary["failed_seeds"][1]
    always = Case("never", lambda seed: make(1), 0.01, (1,), platform="CPU")
    with pytest.raises(RuntimeError, match="no seed could be prepared"), pytest.warns(UserWarning):
        run_case(always, tmp_path)
