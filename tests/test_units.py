"""Real units: a material's grains mapped to the reduced units and back.

The check against a published number: the duration of the impact of two elastic spheres,
T = 2.87 (m*² / (R* E*² V))^{1/5} (K. L. Johnson, *Contact Mechanics*, Cambridge
University Press, 1985, ch. 11), with m* = m/2, R* = d/4, E* = E/(2(1 - ν²)) for two
identical spheres meeting at V.  The package's reduced units carry it through Material;
reduced units (σ, m, K, τ) everywhere but in the SI numbers of the test.
"""

import math

import numpy as np
import pytest

import openmm_granular as g
from openmm_granular.engine.law.units import QUANTITIES

#: 200 GPa, ν = 0.3, 7800 kg/m³, 1 cm: steel-like numbers (the check holds for any).
STEEL_LIKE = g.Material(200e9, 0.3, 7800.0, 0.01, name="steel-like")


def _johnson(material, speed):
    e_star = material.youngs_modulus / (2.0 * (1.0 - material.poisson_ratio**2))
    m_star = material.density * math.pi * material.diameter**3 / 12.0
    r_star = material.diameter / 4.0
    return 2.87 * (m_star**2 / (r_star * e_star**2 * speed)) ** 0.2


@pytest.mark.parametrize("speed", [0.01, 1.0, 10.0])  # m/s
def test_the_collision_time_in_si_is_johnsons(speed):
    reduced = g.collision_time(STEEL_LIKE.to_reduced(speed, "velocity"), reduced_mass=0.5)
    assert STEEL_LIKE.to_si(reduced, "time") == pytest.approx(_johnson(STEEL_LIKE, speed),
                                                              rel=1e-3)  # 2.87: 3 figures


def test_two_grains_in_openmm_touch_as_long_as_johnson_says():
    """The whole chain: two grains of the material meeting at 1 m/s in OpenMM (the
    package's Hertz law, velocity Verlet), their contact timed, the time in seconds."""
    grains = g.Material(70e9, 0.22, 2500.0, 0.004, name="glass-like")
    speed = grains.to_reduced(1.0, "velocity")  # the approach speed, in σ/τ
    t_c = g.collision_time(speed, reduced_mass=0.5)
    dt = t_c / 4000
    packing = g.chain(2)
    sim = g.make_simulation(packing, dt=dt, platform="Reference", integrator="velocity-verlet")
    sim.context.setVelocities(np.array([[0.5 * speed, 0, 0], [-0.5 * speed, 0, 0]]))
    touching, steps = [], 0
    while steps < 3 * 4000 and (not touching or touching[-1]):
        sim.step(1)
        steps += 1
        x = sim.context.getState(getPositions=True).getPositions(asNumpy=True)._value[:, 0]
        touching.append(x[1] - x[0] < 1.0)  # σ_ij = 1: the two mean grains
    assert not touching[-1], "still in contact after three collision times"
    contact = sum(touching) * dt
    assert grains.to_si(contact, "time") == pytest.approx(_johnson(grains, 1.0), rel=2e-3)


def test_every_quantity_goes_to_si_and_back():
    for quantity, (_, powers) in QUANTITIES.items():
        assert STEEL_LIKE.to_reduced(STEEL_LIKE.to_si(0.37, quantity), quantity) == (
            pytest.approx(0.37, rel=1e-15))
    assert STEEL_LIKE.unit("energy") == pytest.approx(STEEL_LIKE.stiffness, rel=1e-15)
    assert STEEL_LIKE.unit("mass") == STEEL_LIKE.mass
    assert STEEL_LIKE.unit("force") == pytest.approx(STEEL_LIKE.stiffness / 0.01, rel=1e-15)


@pytest.mark.parametrize("args, name", [
    ((0.0, 0.3, 7800.0, 0.01), "youngs_modulus"),
    ((200e9, 0.5, 7800.0, 0.01), "poisson_ratio"),
    ((200e9, 0.3, -1.0, 0.01), "density"),
    ((200e9, 0.3, 7800.0, float("nan")), "diameter"),
])
def test_bad_material_parameters_are_refused_by_name(args, name):
    with pytest.raises(ValueError, match=name):
        g.Material(*args)
    with pytest.raises(ValueError, match="quantity='pressure'"):
        STEEL_LIKE.unit("pressure")
