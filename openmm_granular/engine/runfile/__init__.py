"""The run file: one HDF5 file per run (layout in ``docs/run-format.md``).

Rooms:

``writer``
    Streams appended while the run goes (SWMR, flushed, crash-safe), or kept in memory.
``reader``
    :class:`~.reader.RunFile` and :func:`~.reader.load_run`: a run file opened for
    analysis, as numpy arrays or an ``xarray.Dataset``.
``integrity``
    A file checked in a separate process before it is read: a damaged file gives an
    error, never a hang.

No OpenMM here: a run file is read on any machine with h5py.
"""
