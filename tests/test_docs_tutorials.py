"""Every tutorial's figure shows data: each panel holds finite points.

A tutorial whose fit range selects nothing draws empty axes, and sphinx-gallery builds
it without a warning (the jammed-packing tutorial did).  Here each tutorial runs as the
site build runs it, on its own small sizes, and every axis of every figure it leaves
open must draw finite points (:func:`~openmm_granular.analysis.plotting.empty_axes`); the
site build refuses such a figure too (``docs/conf.py``'s scraper).  Reduced units: the
tutorials' own (σ, m, K, τ).
"""

import json
import os
import subprocess
import sys
from pathlib import Path

import pytest
from matplotlib.figure import Figure

from openmm_granular.analysis.plotting import data_points, empty_axes

ROOT = Path(__file__).resolve().parents[1]
TUTORIALS = sorted((ROOT / "docs" / "tutorials").glob("t??_*.py"))

#: Runs one tutorial (not as ``__main__``: the Dask tutorial's worker processes import
#: the parent's main module) and prints each open figure's panels: title, finite points.
RUNNER = """
import json, runpy, sys
import matplotlib.pyplot as plt
from openmm_granular.analysis.plotting import data_points
runpy.run_path(sys.argv[1], run_name="tutorial")
print(json.dumps([[[ax.get_title(), data_points(ax)] for ax in plt.figure(n).axes
                   if ax.get_visible()] for n in plt.get_fignums()]))
"""


def test_there_are_tutorials():
    assert len(TUTORIALS) >= 6


@pytest.mark.parametrize("script", TUTORIALS, ids=[t.stem for t in TUTORIALS])
def test_every_panel_of_every_tutorial_figure_holds_finite_points(script, tmp_path):
    env = dict(os.environ, MPLBACKEND="Agg", TQDM_DISABLE="1",
               DASK_LOGGING__DISTRIBUTED="warning",
               PYTHONPATH=os.pathsep.join([str(ROOT), os.environ.get("PYTHONPATH", "")]))
    done = subprocess.run([sys.executable, "-c", RUNNER, str(script)], cwd=tmp_path, env=env,
                          capture_output=True, text=True, timeout=600)
    assert done.returncode == 0, done.stderr[-3000:]
    figures = json.loads(done.stdout.strip().splitlines()[-1])
    assert figures, f"{script.name} leaves no figure open"
    empty = [title for panels in figures for title, points in panels if points == 0]
    assert empty == [], f"{script.name}: panels with no finite point: {empty}"


def test_empty_axes_finds_a_panel_that_draws_nothing():
    """What the test above relies on: the checks of the tutorial that drew empty axes
    (a log plot of an empty selection), and of panels that do draw."""
    fig = Figure()
    jammed, image, bars, zeros = fig.subplots(1, 4)
    mask = [False] * 5
    jammed.loglog([x for x, m in zip(range(5), mask) if m], [])
    image.imshow([[0.0, 1.0], [2.0, float("nan")]])
    bars.bar([1, 2], [3, 4])
    zeros.semilogy([1, 2, 3], [0.0, 0.0, -1.0])
    assert empty_axes(fig) == [jammed, zeros]
    assert data_points(image) == 3 and data_points(bars) == 2
    jammed.errorbar([1.0, 2.0], [1.0, 0.5], yerr=[0.1, 0.1])
    assert empty_axes(fig) == [zeros]


def test_the_code_of_the_extending_page_runs_and_its_stream_follows_the_wave():
    """docs/extending.md's reporter, as a reader would paste it."""
    import contextlib
    import io
    import re

    text = (ROOT / "docs" / "extending.md").read_text()
    (block,) = re.findall(r"```python\n(.*?)```", text, re.DOTALL)
    space = {}
    with contextlib.redirect_stdout(io.StringIO()):
        exec(compile(block, "docs/extending.md", "exec"), space)
    x = space["writer"].arrays()["fastest"]["x"]
    assert len(x) == 10 and x[-1] > x[0] + 2.0  # σ: the peak travels with the wave
