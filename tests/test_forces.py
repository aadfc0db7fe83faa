"""The Hertz law: numpy reference against the analytic form, OpenMM against numpy."""

import numpy as np
import pytest

import openmm_granular as g
from openmm_granular.engine.reports.state import read_state


def test_reference_law_values_and_zero_beyond_contact():
    sigma = np.array([1.0, 1.0, 1.2, 0.85])
    r = np.array([0.99, 1.0, 1.3, 0.8])
    energy = g.hertz_energy(r, sigma)
    np.testing.assert_allclose(energy[0], 0.01**2.5, rtol=1e-12)
    assert energy[1] == 0.0 and energy[2] == 0.0  # at and beyond contact: no attraction
    np.testing.assert_allclose(energy[3], (0.05 / 0.85) ** 2.5, rtol=1e-12)
    force = g.hertz_force_magnitude(r, sigma)
    np.testing.assert_allclose(force[0], 2.5 * 0.01**1.5, rtol=1e-12)
    assert force[1] == 0.0 and force[2] == 0.0
    assert np.all(force >= 0)


@pytest.mark.parametrize("alpha", [2.5, 2.0])
def test_reference_force_is_minus_energy_derivative(alpha):
    sigma = 1.1
    r = np.linspace(0.9, 1.09, 25)
    h = 1e-6
    numeric = -(g.hertz_energy(r + h, sigma, alpha=alpha)
                - g.hertz_energy(r - h, sigma, alpha=alpha)) / (2 * h)
    np.testing.assert_allclose(g.hertz_force_magnitude(r, sigma, alpha=alpha), numeric,
                               rtol=1e-6, atol=1e-12)


@pytest.mark.parametrize("alpha", [2.5, 2.0])
@pytest.mark.parametrize("radii", [(0.5, 0.5), (0.5, 0.7), (0.35, 0.49)])
def test_openmm_pair_matches_analytic(radii, alpha):
    sigma = sum(radii)
    for overlap in (1e-3, 1e-2, 0.05, -0.01):
        r = sigma * (1 - overlap)
        packing = g.Packing([[2.0, 2.0], [2.0 + r, 2.0]], radii, [1.0, 1.0], [10.0, 5.0],
                            (False, False))
        sim = g.make_simulation(packing, dt=0.01, platform="Reference", alpha=alpha)
        snap = read_state(sim)
        expected_energy = g.hertz_energy(r, sigma, alpha=alpha)
        expected_force = g.hertz_force_magnitude(r, sigma, alpha=alpha)
        np.testing.assert_allclose(snap.potential_energy, expected_energy, rtol=1e-10, atol=1e-300)
        # equal and opposite, along the line of centres, repulsive
        np.testing.assert_allclose(snap.forces[1], [expected_force, 0.0], rtol=1e-10, atol=1e-300)
        np.testing.assert_allclose(snap.forces[0], -snap.forces[1], rtol=1e-12, atol=1e-300)


def test_openmm_force_matches_finite_difference_of_openmm_energy():
    radii = (0.5, 0.6)
    packing = g.Packing([[2.0, 2.0], [3.0, 2.2]], radii, [1.0, 1.3], [10.0, 5.0], (False, False))
    sim = g.make_simulation(packing, dt=0.01, platform="Reference")
    f = read_state(sim).forces[1]
    h = 1e-6
    for axis in range(2):
        energies = []
        for sign in (1, -1):
            pos = np.array(packing.positions)
            pos[1, axis] += sign * h
            sim.context.setPositions(np.column_stack([pos, np.zeros(2)]))
            energies.append(read_state(sim).potential_energy)
        np.testing.assert_allclose(f[axis], -(energies[0] - energies[1]) / (2 * h), rtol=1e-6)


def test_openmm_lattice_energy_matches_numpy_with_periodic_images():
    # a compressed, mass- and size-disordered periodic packing: every pair, images included
    base = g.hexagonal(8, 6, periodic_x=True)
    rng = np.random.default_rng(0)
    radii = 0.5 + 0.02 * rng.random(base.n)
    packing = g.Packing(base.positions + 0.02 * rng.standard_normal((base.n, 2)), radii,
                        base.masses, base.box, base.periodic)
    sim = g.make_simulation(packing, dt=0.001, platform="Reference", max_overlap=0.2)
    snap = read_state(sim)
    c = packing.contacts()
    raw = np.abs(packing.positions[c.j] - packing.positions[c.i]).max(axis=1)
    assert np.any(raw > 2.0)  # some contacts act through the periodic boundary
    np.testing.assert_allclose(snap.potential_energy, g.hertz_energy(c.distance, c.sigma).sum(),
                               rtol=1e-10)
    np.testing.assert_allclose(snap.forces.sum(axis=0), 0.0, atol=1e-14)


@pytest.mark.parametrize("alpha", [2.0, 2.5, 3.0])
def test_the_compiled_pair_law_equals_the_numpy_reference(alpha):
    """hertz_pair (numba: FIRE, the compiled report sums, the sheared stress) against
    hertz_energy and hertz_force_magnitude, over five decades of overlap and two radii."""
    from openmm_granular.engine.law.forces import hertz_pair

    rng = np.random.default_rng(3)
    sigma = rng.choice([1.0, 1.4], 200) * rng.uniform(0.9, 1.1, 200)
    strain = 10.0 ** rng.uniform(-6, -1, 200)
    r = sigma * (1.0 - strain)
    for K in (1.0, 0.37):
        pairs = np.array([hertz_pair(1.0 - ri / si, si, K, alpha) for ri, si in zip(r, sigma)])
        np.testing.assert_allclose(pairs[:, 0], g.hertz_energy(r, sigma, K=K, alpha=alpha),
                                   rtol=1e-13, atol=0)
        np.testing.assert_allclose(pairs[:, 1],
                                   g.hertz_force_magnitude(r, sigma, K=K, alpha=alpha),
                                   rtol=1e-13, atol=0)


def test_the_pair_law_is_written_once_in_python():
    """No module but ``engine/law/forces.py`` raises a strain to the Hertz exponent: the
    minimiser, the report sums and the theory call the law (the C++ has one of its own,
    ``internal/HertzPair.h``, tested against the numpy one in test_plugin and
    test_compiled_sums)."""
    import re
    from pathlib import Path

    import openmm_granular

    law = re.compile(r"\*\* ?\(?(state\.)?alpha|sqrt\(strain")
    root = Path(openmm_granular.__file__).parent
    found = [f"{path.relative_to(root)}:{n}" for path in root.rglob("*.py")
             if path.name != "forces.py"
             for n, line in enumerate(path.read_text().splitlines(), 1) if law.search(line)]
    assert found == []
    assert law.search((root / "engine" / "law" / "forces.py").read_text())


def test_the_pair_law_is_written_once_in_cpp():
    """In the plugin's C++ only ``internal/HertzPair.h`` raises a strain to the exponent (as
    C++ for the host passes, as source text for the device kernel); the force pass, the
    report sums and the device kernel call it.  The C++ tests keep a law of their own, the
    oracle they check the plugin against."""
    import re
    from pathlib import Path

    import openmm_granular

    law = re.compile(r"\b(std::)?pow\(|sqrt\(s\)|SQRT\(|POW\(")
    cpp = Path(openmm_granular.__file__).parent / "engine" / "cpp"
    sources = [path for path in cpp.rglob("*") if path.suffix in (".cpp", ".h")
               and "tests" not in path.relative_to(cpp).parts and "lib" not in path.parts]
    found = sorted({path.name for path in sources
                    for line in path.read_text().splitlines() if law.search(line)})
    assert found == ["HertzPair.h"]
