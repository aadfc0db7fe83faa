"""Each protocol's smallest mode runs, and its numbers say what the protocol claims."""

import importlib.util
import json
from pathlib import Path

import pytest

PROTOCOLS = Path(__file__).resolve().parents[1] / "protocols"


def _load(name):
    spec = importlib.util.spec_from_file_location(name, PROTOCOLS / f"{name}.py")
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def test_orientation_quick(tmp_path, capsys):
    assert _load("orientation").main(["--quick", "--out", str(tmp_path)]) == 0
    assert "layers" in capsys.readouterr().out
    results = json.loads((tmp_path / "orientation-quick.json").read_text())["results"]
    layers, rows = results["layers"], results["rows"]
    assert layers["max_vy"]["Reference"] == 0.0  # a planar wave in "layers" is exactly 1D
    # round-off grows transverse motion in "rows" (measured: ~50x more than in "layers")
    assert rows["max_vy"]["CPU"] > 10 * layers["max_vy"]["CPU"]
    assert rows["max_dvx"]["CPU"] > layers["max_dvx"]["CPU"]


@pytest.fixture(scope="module")
def chain_1d_quick(tmp_path_factory):
    """One --quick run of chain_1d (~1 min), shared by the tests that read it."""
    out = tmp_path_factory.mktemp("chain_1d")
    assert _load("chain_1d").main(["--quick", "--out", str(out)]) == 0
    return out, json.loads((out / "chain_1d-quick.json").read_text())


def test_chain_1d_quick_interface_check(chain_1d_quick):
    import math

    out, record = chain_1d_quick
    assert (out / "chain_1d-quick_interface.png").stat().st_size > 10_000
    for row in record["interface"]:
        assert all(math.isfinite(v) for v in row.values())
        # the leading transmitted wave against 4A/(1+A)² (measured: +0.6 % at A = 0.8, 1.25)
        assert row["transmitted"] == pytest.approx(row["model_transmitted"], rel=0.05)
        assert row["max_overlap"] < 0.1  # small-strain range


def test_protocol_file_errors_name_the_key(tmp_path):
    module = _load("chain_1d")
    bad = tmp_path / "bad.toml"
    bad.write_text("[interface]\nratios = [0.8]\nbeads = 'many'\n")
    with pytest.raises(ValueError, match="key 'beads' must be int"):
        module.load_parameters(bad)
    bad.write_text("[interface]\nratio = [0.8]\n")
    with pytest.raises(ValueError, match="unknown key 'ratio'"):
        module.load_parameters(bad)


def test_chain_1d_quick_disordered_chains(chain_1d_quick):
    import math

    out, record = chain_1d_quick
    assert (out / "chain_1d-quick_disorder.png").stat().st_size > 10_000
    for row in record["disorder"]:
        for key in ("rate", "rate_error", "rate_over_eps2", "model_rate", "ratio_to_model"):
            assert math.isfinite(row[key]) and row[key] > 0, key
        assert row["max_overlap"] < 0.1
    # the rate grows roughly as ε² at weak disorder (measured here: ε^2.29; the collision
    # model on the same masses decays ~3x faster, a finding the JSON reports)
    assert 1.7 < record["rate_exponent"]["value"] < 2.7
