"""Packings: lattice geometry, mass disorder, HDF5 round trip, and errors on bad input."""

import numpy as np
import pytest

import openmm_granular as g
from openmm_granular import PackingError, PlatformError
from openmm_granular.engine.model.lattices import LAYER_SPACING


@pytest.mark.parametrize("orientation", ["layers", "rows"])
def test_hexagonal_lattice_touches_six_neighbours_at_zero_overlap(orientation):
    p = g.hexagonal(12, 8, orientation=orientation, periodic_x=True)
    c = p.contacts(margin=1e-9)
    assert p.n == 96
    np.testing.assert_allclose(c.distance, 1.0, atol=1e-12)  # touching, zero pressure
    assert c.max_relative_overlap() < 1e-12
    coordination = np.bincount(np.concatenate([c.i, c.j]), minlength=p.n)
    assert np.all(coordination == 6)
    angles = np.degrees(np.arctan2(c.separation[:, 1], c.separation[:, 0])) % 180
    expected = {30, 90, 150} if orientation == "layers" else {0, 60, 120}
    assert set(np.round(angles).astype(int)) == expected


def test_open_hexagonal_has_room_and_starts_at_left():
    p = g.hexagonal(10, 4, room=(1.0, 5.0))
    assert p.periodic == (False, True)
    assert p.positions[:, 0].min() == pytest.approx(1.5)
    assert p.box[0] == pytest.approx(1.5 + 9 * LAYER_SPACING + 0.5 + 5.0)
    assert p.box[1] == 4


def test_chain_geometry():
    p = g.chain(7)
    np.testing.assert_allclose(np.diff(p.positions[:, 0]), 1.0)
    assert p.periodic == (False, False)
    assert p.contacts(margin=1e-9).distance.size == 6


def test_mass_disorder_statistics_and_seed():
    p = g.hexagonal(100, 40, mass_disorder=0.1, seed=7)
    q = g.hexagonal(100, 40, mass_disorder=0.1, seed=7)
    np.testing.assert_array_equal(p.masses, q.masses)
    assert p.masses.mean() == pytest.approx(1.0, abs=4 * 0.1 / np.sqrt(p.n))
    assert p.masses.std() == pytest.approx(0.1, rel=0.05)
    unseeded = g.hexagonal(10, 4, mass_disorder=0.1)
    assert unseeded.seed is not None  # the seed that made it is recorded
    np.testing.assert_array_equal(g.hexagonal(10, 4, mass_disorder=0.1, seed=unseeded.seed).masses,
                                  unseeded.masses)


def test_non_positive_mass_draw_is_an_error_unless_truncated():
    with pytest.raises(PackingError, match="mass_disorder=0.5.*truncated"):
        g.hexagonal(50, 20, mass_disorder=0.5, seed=1)
    p = g.hexagonal(50, 20, mass_disorder=0.5, seed=1, mass_distribution="truncated")
    assert p.masses.min() >= 0.1 and p.masses.max() <= 1.9
    assert p.masses.mean() == pytest.approx(1.0, abs=0.05)


def test_packing_hdf5_round_trip(tmp_path):
    p = g.hexagonal(6, 4, mass_disorder=0.05, seed=3, orientation="rows")
    g.save_packing(p, tmp_path / "p.h5")
    q = g.load_packing(tmp_path / "p.h5")
    for key in ("positions", "radii", "masses", "box"):
        np.testing.assert_array_equal(getattr(p, key), getattr(q, key))
    assert (q.periodic, q.kind, q.params, q.seed) == (p.periodic, p.kind, p.params, p.seed)
    with pytest.raises(FileExistsError):
        g.save_packing(p, tmp_path / "p.h5")


def test_packing_is_immutable():
    p = g.chain(3)
    with pytest.raises(ValueError):
        p.positions[0, 0] = 5.0
    with pytest.raises(AttributeError):
        p.masses = np.ones(3)


def _pair(positions, radii=(0.5, 0.5), masses=(1.0, 1.0)):
    return g.Packing(positions, radii, masses, [10.0, 10.0], (False, False))


@pytest.mark.parametrize("kwargs, message", [
    (dict(masses=(1.0, 0.0)), "masses must be > 0"),
    (dict(masses=(1.0, -1.0)), "masses must be > 0"),
    (dict(radii=(0.5, 0.0)), "radii must be > 0"),
    (dict(radii=(0.5, np.nan)), "radii contains NaN"),
    (dict(masses=(1.0, np.inf)), "masses contains NaN"),
])
def test_bad_particle_properties(kwargs, message):
    with pytest.raises(PackingError, match=message):
        _pair([[2.0, 2.0], [3.0, 2.0]], **kwargs)


def test_nan_position_and_outside_open_domain():
    with pytest.raises(PackingError, match="positions contains NaN"):
        _pair([[2.0, np.nan], [3.0, 2.0]])
    with pytest.raises(PackingError, match="open axis x"):
        _pair([[-1.0, 2.0], [3.0, 2.0]])


def test_duplicate_positions_and_large_overlaps_are_refused_before_a_run():
    with pytest.raises(PackingError, match="duplicate positions: particles 0 and 1"):
        g.make_simulation(_pair([[2.0, 2.0], [2.0, 2.0]]), dt=0.01, platform="Reference")
    big = _pair([[2.0, 2.0], [2.8, 2.0]])
    with pytest.raises(PackingError, match=r"δ/σ = 0.2.*max_overlap=0.1"):
        g.make_simulation(big, dt=0.01, platform="Reference")
    g.make_simulation(big, dt=0.01, platform="Reference", max_overlap=0.25)  # the override


def test_lattice_parameter_errors():
    with pytest.raises(PackingError, match="ny=5 must be even"):
        g.hexagonal(10, 5, orientation="rows")
    with pytest.raises(PackingError, match="orientation='diagonal'"):
        g.hexagonal(10, 4, orientation="diagonal")
    with pytest.raises(PackingError, match="nx=2.5"):
        g.hexagonal(2.5, 4)
    with pytest.raises(PackingError, match="mass_disorder=-0.1"):
        g.chain(10, mass_disorder=-0.1)
    with pytest.raises(PackingError, match="nx=9 must be even"):
        g.hexagonal(9, 4, periodic_x=True)


def test_unknown_platform_and_bad_precision():
    with pytest.raises(PlatformError, match="platform 'Metal' is not available here; available: .*Reference"):
        g.get_platform("Metal")
    with pytest.raises(PlatformError, match="Reference platform computes in double"):
        g.get_platform("Reference", precision="single")
    with pytest.raises(PlatformError, match="precision='quad'"):
        g.get_platform("CPU", precision="quad")


def test_timestep_beyond_stability_is_refused_before_the_run():
    p = g.chain(20)
    limit = g.collision_time(0.01, reduced_mass=0.5) / 10
    with pytest.raises(ValueError, match=r"dt=.* beyond the stability limit"):
        g.run_impulse(p, 0.01, dt=1.01 * limit, steps=10, platform="Reference")
    with pytest.raises(ValueError, match="impact_speed=-1"):
        g.run_impulse(p, -1, steps=10, platform="Reference")
    with pytest.raises(ValueError, match="steps=0"):
        g.run_impulse(p, 0.01, steps=0, platform="Reference")


def test_collision_time_matches_direct_integration():
    # integrate a head-on collision of two unit masses under V = δ^{5/2}
    speed = 0.01
    t_c = g.collision_time(speed)
    dt = t_c / 20000
    x, v, t = 0.0, speed, 0.0  # x: overlap, v: approach speed
    while True:
        a = 2.5 * max(x, 0.0) ** 1.5 / 0.5  # relative acceleration, reduced mass 1/2
        v -= a * dt
        x += v * dt
        t += dt
        if x < 0:
            break
    assert t == pytest.approx(t_c, rel=1e-3)


def test_compressed_lattice_overlaps_every_contact_by_delta0():
    import openmm_granular as g
    from openmm_granular.engine.model.contacts import find_contacts
    from openmm_granular.engine.model.lattices import LAYER_SPACING, grain_spacing

    p = g.hexagonal(10, 6, periodic_x=True, compression=0.02)
    contacts = find_contacts(p.positions, p.radii, p.box, p.periodic)
    assert len(contacts.overlap) == 3 * p.n  # six neighbours each, every one compressed
    np.testing.assert_allclose(contacts.overlap, 0.02, atol=1e-12)
    assert grain_spacing(p) == pytest.approx(LAYER_SPACING * 0.98)
    with pytest.raises(g.PackingError, match="periodic_x"):
        g.hexagonal(10, 6, compression=0.02)
    with pytest.raises(g.PackingError, match="compression"):
        g.hexagonal(10, 6, periodic_x=True, compression=0.3)
