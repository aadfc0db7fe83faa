"""What importing and using the package leaves alone: the modules it loads, matplotlib's
state.  Reading a run file needs h5py and numpy only (no OpenMM, no numba); the
package's figures never choose a backend nor enter pyplot's list of figures (a notebook
user's open figures stay open).  No physics (no units).
"""

import ast
import subprocess
import sys
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
PACKAGE = ROOT / "openmm_granular"


def _python(code, tmp_path):
    done = subprocess.run([sys.executable, "-c", code], cwd=tmp_path, capture_output=True,
                          text=True, timeout=300, env={"PYTHONPATH": str(ROOT),
                                                       "PATH": "/usr/bin:/bin"})
    assert done.returncode == 0, done.stderr[-3000:]
    return done.stdout.split()


@pytest.fixture(scope="module")
def run_file(tmp_path_factory):
    import openmm_granular as g

    path = tmp_path_factory.mktemp("run") / "run.h5"
    g.run_impulse(g.hexagonal(10, 4), 0.01, steps=50, interval=10, platform="Reference",
                  output=path)
    return path


def test_reading_a_run_file_loads_neither_openmm_nor_numba(run_file, tmp_path):
    loaded = _python(f"""
import sys
from openmm_granular.engine.runfile.reader import load_run, RunFile
import openmm_granular as g
run = g.load_run({str(run_file)!r})
assert run.packing.n == 40 and run.complete
g.to_xarray(run, "bins")
print(*[m for m in ("openmm", "numba", "matplotlib", "mdtraj") if m in sys.modules])
""", tmp_path)
    assert loaded == []


def test_no_module_of_the_package_chooses_a_backend_or_imports_pyplot():
    found = []
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.Call) and getattr(node.func, "attr", None) == "use" and (
                    getattr(node.func.value, "id", None) == "matplotlib"):
                found.append(f"{path.relative_to(ROOT)}:{node.lineno} matplotlib.use")
            names = ([a.name for a in node.names] if isinstance(node, ast.Import) else
                     [f"{node.module}.{a.name}" for a in node.names]
                     if isinstance(node, ast.ImportFrom) and node.module else [])
            found += [f"{path.relative_to(ROOT)}:{node.lineno} {n}" for n in names
                      if n == "matplotlib.pyplot"]
    assert found == []


def test_a_package_figure_leaves_a_users_backend_and_figures_alone(run_file, tmp_path):
    picture = tmp_path / "bins.png"
    out = _python(f"""
import matplotlib
matplotlib.use("svg")
import matplotlib.pyplot as plt
mine = plt.figure()
from openmm_granular.analysis.plotting import pyplot, save
fig, ax = pyplot().subplots(figsize=(3, 2))
ax.plot([0, 1], [1, 0])
save(fig, {str(picture)!r})
print(matplotlib.get_backend(), plt.get_fignums() == [mine.number])
""", tmp_path)
    assert out == ["svg", "True"] and picture.stat().st_size > 1000


def test_no_text_of_a_package_figure_is_set_below_8_points():
    """The Fig. 2 panels and the ensemble's scaling.png had 6-7 pt text, unreadable at the
    size the pages show them."""
    small = []
    for path in PACKAGE.rglob("*.py"):
        for node in ast.walk(ast.parse(path.read_text())):
            if isinstance(node, ast.keyword) and node.arg == "fontsize" and isinstance(
                    node.value, ast.Constant) and isinstance(node.value.value, (int, float)):
                if node.value.value < 8:
                    small.append(f"{path.relative_to(ROOT)}:{node.value.lineno}")
    assert small == []
