"""
A sweep on a Dask cluster
=========================

:func:`~openmm_granular.workflow.sweep.sweep` runs every combination of varied parameters
over seeds on Dask: a local cluster of worker processes, the workers of a running
scheduler, or a ``distributed.Client`` of one's own (the same code path: here a
``LocalCluster`` stands in for a remote one).
Every run goes through the sweep's store, so a rerun reuses what is complete.
Reduced units: σ, m, K, τ.
"""

import tempfile

import matplotlib.pyplot as plt
from distributed import Client, LocalCluster

from openmm_granular.workflow.sweep import sweep

out = tempfile.mkdtemp()
spec = dict(sweep=dict(out=out, seeds=[0, 1]),
            base=dict(packing="hexagonal", nx=40, ny=4, mass_distribution="truncated",
                      impact_speed=0.01, duration=60.0, platform="Reference", interval=50),
            vary=dict(mass_disorder=[0.2, 0.4]))
rows = sweep(spec, workers=2, progress=False)
for r in rows:
    print(r["label"], r["status"], f"{r['amplitude_rate']:.4f} per grain")

fig, ax = plt.subplots(figsize=(4.5, 3.5))
for seed, marker in ((0, "o"), (1, "s")):
    mine = [r for r in rows if r["seed"] == seed]
    ax.errorbar([r["mass_disorder"] for r in mine], [r["amplitude_rate"] for r in mine],
                yerr=[r["amplitude_rate_error"] for r in mine], fmt=marker + "-",
                label=f"seed {seed}")
ax.set_xlabel("mass disorder ε")
ax.set_ylabel("amplitude decay rate (1/grain)")
ax.legend()
fig.tight_layout()

# %%
# The same spec on a client of one's own (a dask-jobqueue or Kubernetes cluster's, made
# the same way; ``scheduler="tcp://host:8786"`` connects to a running one instead):
# everything is reused, and the client is left open for what comes next.
with LocalCluster(n_workers=1, threads_per_worker=1, dashboard_address=None) as cluster:
    with Client(cluster) as client:
        again = sweep(spec, client=client, progress=False)
        print({r["status"] for r in again}, client.status)
