"""The package as a user gets it: a wheel in a fresh virtual environment, run from nowhere."""

import json
import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]


def _uv():
    """The ``uv`` installer (a test dependency: it fills a fresh venv in seconds)."""
    found = shutil.which("uv", path=str(Path(sys.executable).parent)) or shutil.which("uv")
    if found is None:
        pytest.skip("uv is not installed (pip install 'openmm-granular[test]')")
    return found


def test_a_wheel_in_a_fresh_venv_reproduces_chain_1d_from_an_empty_folder(tmp_path):
    """Build the wheel, install it (and its dependencies) into a new venv, and run
    ``openmm-granular reproduce --quick --only chain_1d`` in an empty folder (~1 min)."""
    uv = _uv()
    dist = tmp_path / "dist"
    subprocess.run([sys.executable, "-m", "pip", "wheel", "-q", "--no-deps", "-w", str(dist),
                    str(ROOT)], check=True, capture_output=True, timeout=600)
    wheel, = dist.glob("openmm_granular-*.whl")
    env = {k: v for k, v in os.environ.items() if k not in ("PYTHONPATH", "VIRTUAL_ENV")}
    env["UV_PYTHON_DOWNLOADS"] = "never"  # this interpreter, never a downloaded one
    venv = tmp_path / "fresh"
    subprocess.run([uv, "venv", "-q", "--python", sys.executable, str(venv)], check=True,
                   env=env, timeout=120)
    python = venv / "bin" / "python"
    subprocess.run([uv, "pip", "install", "-q", "--python", str(python), str(wheel)],
                   check=True, env=env, timeout=900)
    empty = tmp_path / "empty"
    empty.mkdir()
    where = subprocess.run([str(python), "-c", "import openmm_granular; "
                            "print(openmm_granular.__file__)"], cwd=empty, env=env,
                           check=True, capture_output=True, text=True).stdout.strip()
    assert Path(where).is_relative_to(venv)  # the installed copy, not this checkout
    result = subprocess.run([str(venv / "bin" / "openmm-granular"), "reproduce", "--quick",
                             "--only", "chain_1d", "--out", "repro"], cwd=empty, env=env,
                            capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stderr[-3000:]
    summary = json.loads((empty / "repro" / "chain_1d" / "chain_1d-quick.json").read_text())
    assert summary["protocol"] == "chain_1d" and len(summary["key"]) == 64
    # the parameter file came from the installed package's data
    assert (empty / "repro" / "chain_1d" / "chain_1d.toml").read_text() == (
        ROOT / "openmm_granular" / "paper" / "config" / "chain_1d.toml").read_text()
    assert "Appendix (1D)" in (empty / "repro" / "report.md").read_text()
    # a protocol on its own, from the installed package: its --help names the packaged file
    help_text = subprocess.run([str(venv / "bin" / "openmm-granular"), "run", "fig2a",
                                "--help"], cwd=empty, env=env, check=True,
                               capture_output=True, text=True).stdout
    assert "--quick" in help_text and "fig2a" in help_text
