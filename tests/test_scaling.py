"""Zero-pressure scale invariance: v/U_p against t U_p^{1/5} does not depend on U_p.

It holds up to geometric corrections of relative order δ/σ ∝ U_p^{4/5}: the contact
angles of the lattice change as it compresses.  Measured here (50 layers, 5000 steps,
front ~35 layers out): the largest profile difference to U_p = 1e-4 is 0.6 % of the
peak for U_p = 1e-3 and 4.8 % for U_p = 1e-2; it is a small shift in wave speed
(~0.3 % at U_p = 1e-2) that accumulates along the path, not a change of shape.
"""

import numpy as np
import pytest

import openmm_granular as g
from openmm_granular.engine.model.lattices import LAYER_SPACING


@pytest.fixture(scope="module")
def profiles():
    p = g.hexagonal(50, 3)
    # one bin per layer, edges halfway between layers, so that the small displacements
    # (∝ U_p^{4/5}) never carry a grain across a bin edge
    bins = g.Bins.covering(p, LAYER_SPACING, origin=p.positions[:, 0].min() - LAYER_SPACING / 2)
    platform = (dict(platform="OpenCL", precision="double")
                if "OpenCL" in g.engine.law.system.available_platforms() else dict(platform="Reference"))
    out = {}
    for u in (1e-2, 1e-3, 1e-4):
        # the same number of steps at dt ∝ t_c ∝ U_p^{-1/5}: reports at equal t U_p^{1/5}
        run = g.run_impulse(p, u, dt=g.default_timestep(u, p.masses), steps=5000,
                            interval=1000, bins=bins, **platform)
        out[u] = (run.streams["bins"]["time"] * u**0.2, run.streams["bins"]["vx"] / u)
    return out


def test_scaled_profiles_agree_in_the_small_strain_limit(profiles):
    t3, a = profiles[1e-3]
    t4, b = profiles[1e-4]
    np.testing.assert_allclose(t3, t4, rtol=1e-12)
    assert np.nanargmax(b[-1]) > 25  # the wave has travelled
    peak = np.nanmax(b[1:])
    assert np.nanmax(np.abs(a - b)) < 0.01 * peak


def test_departures_from_scale_invariance_grow_as_the_strain(profiles):
    _, ref = profiles[1e-4]
    dev = {u: np.nanmax(np.abs(profiles[u][1] - ref)) for u in (1e-2, 1e-3)}
    # δ/σ ∝ U_p^{4/5}: ten times the speed, 10^{0.8} ≈ 6.3 times the correction
    assert 4.0 < dev[1e-2] / dev[1e-3] < 10.0, dev
