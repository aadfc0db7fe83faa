"""Each protocol's smallest mode runs, and its numbers say what the protocol claims."""

import importlib.util
import json
from pathlib import Path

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
