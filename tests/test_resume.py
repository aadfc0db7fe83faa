"""A run killed with SIGKILL keeps its flushed rows, and resumes to the same numbers."""

import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest

import openmm_granular as g

SCRIPT = """
import sys
import threading
from pathlib import Path
import openmm_granular as g
from openmm_granular.engine.reports import reporters

checkpoint = reporters.CheckpointReporter.report

def report(self, simulation, state):
    # at step 1600 every row is put on disk, but no checkpoint: then wait to be killed
    if simulation.currentStep < STOP:
        return checkpoint(self, simulation, state)
    reporters.drain(simulation)
    self.writer.flush()
    Path(sys.argv[1] + ".stopped").touch()
    threading.Event().wait()

reporters.CheckpointReporter.report = report
p = g.hexagonal(30, 4, mass_disorder=0.1, seed=1, periodic_x=True)
g.run_impulse(p, 0.01, steps=3000, interval=20, thermo_interval=50, n_max=5,
              checkpoint_interval=400, flush_seconds=0, platform="Reference",
              output=sys.argv[1])
"""

#: The step at which the job stops, its rows on disk past its last checkpoint (1200).
STOP = 1600

KWARGS = dict(steps=3000, interval=20, thermo_interval=50, n_max=5, platform="Reference")


def _packing():
    return g.hexagonal(30, 4, mass_disorder=0.1, seed=1, periodic_x=True)


def test_sigkill_leaves_a_readable_file_and_resume_matches_an_uninterrupted_run(tmp_path):
    out = tmp_path / "run.h5"
    script = tmp_path / "job.py"
    script.write_text(SCRIPT.replace("STOP", str(STOP)))
    stopped = Path(f"{out}.stopped")
    job = subprocess.Popen([sys.executable, str(script), str(out)])
    try:
        deadline = time.monotonic() + 300
        while not stopped.exists() and job.poll() is None and time.monotonic() < deadline:
            time.sleep(0.05)
        assert stopped.exists(), "the job did not reach its stop"
        os.kill(job.pid, signal.SIGKILL)
        job.wait()
    finally:
        if job.poll() is None:
            job.kill()

    crashed = g.load_run(out)
    assert not crashed["attrs"].get("complete")
    for stream in ("bins", "thermo", "currents"):
        step = crashed[stream]["step"]
        assert 0 < step.size and np.all(np.diff(step) > 0) and step[-1] == STOP
        assert all(len(col) == step.size for name, col in crashed[stream].items() if name != "k")
        assert np.all(np.isfinite(crashed[stream]["time"]))

    resumed = g.resume_run(out)
    reference = g.run_impulse(_packing(), 0.01, **KWARGS)
    final = g.load_run(out)
    assert final["attrs"]["complete"]
    for stream in ("bins", "thermo", "currents"):
        for col, values in reference.streams[stream].items():
            np.testing.assert_array_equal(final[stream][col], values, err_msg=f"{stream}/{col}")
    assert resumed.energy_drift == reference.energy_drift
    with pytest.raises(ValueError, match="complete run"):
        g.resume_run(out)


def test_resume_needs_a_checkpoint(tmp_path):
    out = tmp_path / "run.h5"
    g.run_impulse(g.hexagonal(10, 4), 0.01, steps=50, platform="Reference", output=out)
    with pytest.raises(ValueError, match="complete run"):
        g.resume_run(out)
    with pytest.raises((FileNotFoundError, OSError)):
        g.resume_run(tmp_path / "missing.h5")
