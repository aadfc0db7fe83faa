"""
Your own protocol: the package's reporters in a plain OpenMM simulation
========================================================================

:func:`~openmm_granular.make_simulation` returns an ordinary ``openmm.app.Simulation``
(one atom per grain in its Topology), so the package's reporters run beside OpenMM's own
``StateDataReporter``: here a chain is hit by hand and its energies followed.  Reduced
units: σ, m, K, τ (OpenMM's nm, amu, kJ/mol and ps map onto them exactly).
"""

import io

import matplotlib.pyplot as plt
from openmm.app import StateDataReporter

import openmm_granular as g
from openmm_granular.engine.runfile.writer import MemoryWriter

packing = g.chain(120)
dt = g.default_timestep(0.05, packing.masses)
simulation = g.make_simulation(packing, dt=dt, platform="Reference")
g.set_velocities(simulation, g.impulse_velocities(packing, 0.05))

writer = MemoryWriter()
log = io.StringIO()
simulation.reporters += [
    g.BinnedVelocityReporter(writer, 50, g.Bins.for_packing(packing)),
    g.ThermoReporter(writer, 50, packing),
    StateDataReporter(log, 500, step=True, potentialEnergy=True, kineticEnergy=True),
]
for reporter in simulation.reporters[:2]:
    reporter.declare()
simulation.step(5000)
print(log.getvalue().splitlines()[:3])

thermo = writer.arrays()["thermo"]
fig, ax = plt.subplots(figsize=(5, 3.5))
ax.plot(thermo["time"], thermo["kinetic"], label="kinetic")
ax.plot(thermo["time"], thermo["potential"], label="potential")
ax.plot(thermo["time"], thermo["total"], "k--", label="total (conserved)")
ax.set_xlabel("t (τ)")
ax.set_ylabel("energy (K)")
ax.legend()
fig.tight_layout()
