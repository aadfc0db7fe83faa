"""Reports: what a running simulation is reduced to, and the reporters that stream it.

One definition, two backends.  The numbers of a report (bin profiles, pressure, contact
number, Fourier currents) are defined once, in numpy (``observables``, on the contacts of
:mod:`~openmm_granular.engine.model.contacts`): that is the reference every other path is
tested against.  Where the plugin's integrator runs on the host, its C++ samplers compute
the same numbers from the context's own arrays (``native_reads``); elsewhere (the custom
force, the CPU and GPU platforms) the numpy numbers come from an OpenMM State, their sums
compiled with numba (``compiled_sums``) so that a report costs less than the State.

Rooms:

``state``
    :func:`~.state.read_state`: the one synchronous read of a simulation, on whichever
    backend serves it; :func:`~.state.set_velocities`.
``reporters``
    The OpenMM reporters (bins, currents, thermodynamics, trajectory, checkpoints) and the
    protocol they share: a row every ``interval`` steps, or blocks of rows taken inside
    the plugin's steps.
``observables``, ``compiled_sums``, ``native_reads``, ``statenumbers``
    The numpy reference, its compiled sums, the plugin's reads, and a State's numbers
    without the unit wrapper's copies.
"""
