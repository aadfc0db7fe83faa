"""Runs: the experiments, from a packing to a run file.

Rooms:

``simulation``
    :func:`~.simulation.make_simulation`: a packing as an ``openmm.app.Simulation`` (its
    system, integrator and platform).
``impulse_run``
    The paper's experiment: :class:`~.impulse_run.RunSpec` → :func:`~.impulse_run.run_impulse`
    → :class:`~openmm_granular.engine.runfile.reader.Run`, and :func:`~.impulse_run.resume_run`.
``strain``
    A periodic box driven through a shear strain, with ``sheared``: the sheared box's
    contacts and its shear stress σ_xy.
"""
