"""The run file: one HDF5 file per run, streams appended while the run goes.

Layout (see ``docs/run-format.md``)::

    /                 attrs: format, format_version, program, version, openmm_version
    /packing          the Packing (openmm_granular.packing.save_packing)
    /parameters       attrs: every run parameter; attrs "<name>_units" give units
    /<stream>/<col>   one group per stream, each column a chunked, resizable dataset
                      along its first axis (one row per report)
    /<stream>/rows    scalar: how many rows are complete and flushed

Crash safety: the file is written in HDF5's single-writer/multiple-reader (SWMR) mode,
whose on-disk structure is consistent at every moment, and flushed at least every
``flush_seconds``; ``rows`` is updated only after the data it counts have been flushed.
A run killed at any point (even SIGKILL) leaves a file that :func:`load_run` opens (it
reads in SWMR mode) with every flushed row, monotonic in time, and no half-written row.
Readers may open the file while the run goes.

Writers are plain classes usable without OpenMM; reporters only feed them.
"""

from __future__ import annotations

import json
import os
import time
from pathlib import Path

import h5py
import numpy as np
import openmm

from . import __version__
from .packing import load_packing, save_packing

__all__ = ["RunWriter", "MemoryWriter", "load_run", "to_xarray", "RUN_FORMAT"]

RUN_FORMAT = "openmm-granular run"
RUN_FORMAT_VERSION = 2

#: Default longest time between two flushes of a run file, in wall-clock seconds.
FLUSH_SECONDS = 2.0

_ROWS = "rows"


class MemoryWriter:
    """Collects streams in memory, with the interface of :class:`RunWriter`."""

    def __init__(self):
        self.streams: dict[str, dict[str, list]] = {}
        self.coords: dict[str, dict[str, np.ndarray]] = {}
        self.parameters: dict = {}

    def write_parameters(self, parameters, units=None):
        self.parameters.update(parameters)

    def declare(self, stream, coords=None, **columns):
        self.streams.setdefault(stream, {c: [] for c in columns})
        self.coords[stream] = {k: np.asarray(v) for k, (v, _) in (coords or {}).items()}

    def start(self):
        pass

    def append(self, stream, **columns):
        table = self.streams.setdefault(stream, {})
        for name, value in columns.items():
            table.setdefault(name, []).append(np.asarray(value))

    def flush(self):
        pass

    def arrays(self):
        """The streams as ``{stream: {column: ndarray}}`` (rows stacked on axis 0)."""
        return {s: {**{c: np.stack(v) for c, v in cols.items() if v}, **self.coords.get(s, {})}
                for s, cols in self.streams.items()}

    def close(self):
        pass


def _encode(value):
    if value is None or isinstance(value, (dict, list, tuple)):
        return json.dumps(value)
    return value


class RunWriter:
    """Writes a run file in SWMR mode; rows become visible at every flush.

    Usage: create, :meth:`write_parameters`, :meth:`declare` every stream, :meth:`start`
    (no new datasets after that: SWMR), then :meth:`append` rows and :meth:`close`.

    Parameters
    ----------
    path : str or Path
        File to create.
    packing : Packing
        Stored under ``/packing``.
    overwrite : bool
        Replace an existing file (default: refuse, so a finished run is never lost).
    flush_seconds : float
        Longest wall-clock time between flushes (0: flush every row).
    """

    def __init__(self, path, packing, *, overwrite=False, flush_seconds=FLUSH_SECONDS):
        self.path = Path(path)
        if self.path.exists() and not overwrite:
            raise FileExistsError(f"{self.path} exists; pass overwrite=True to replace it "
                                  f"(or resume it)")
        if not (np.isfinite(flush_seconds) and flush_seconds >= 0):
            raise ValueError(f"flush_seconds={flush_seconds!r} must be a time >= 0 (s)")
        self.flush_seconds = float(flush_seconds)
        self.file = h5py.File(self.path, "w", libver="latest")
        self.file.attrs.update(format=RUN_FORMAT, format_version=RUN_FORMAT_VERSION,
                               program="openmm-granular", version=__version__,
                               openmm_version=openmm.__version__)
        save_packing(packing, self.file)
        self.file.create_group("parameters")
        self._rows: dict[str, int] = {}
        self._buffer: dict[str, dict[str, list]] = {}
        self._pending: dict[str, int] = {}
        self._last_flush = time.monotonic()

    @classmethod
    def reopen(cls, path, keep_rows, *, flush_seconds=FLUSH_SECONDS):
        """Continue a (possibly crashed) run file, each stream cut to ``keep_rows``.

        The file is copied into a new one (a file killed in SWMR mode can only be opened
        for reading), which then atomically replaces it: at every moment ``path`` holds a
        readable run.

        Parameters
        ----------
        path : str or Path
        keep_rows : dict
            ``{stream: number of rows to keep}``.
        flush_seconds : float

        Returns
        -------
        RunWriter
            Ready to :meth:`start` and :meth:`append`.
        """
        path = Path(path)
        tmp = path.with_name(path.name + ".resume-tmp")
        out = h5py.File(tmp, "w", libver="latest")
        rows = {}
        with h5py.File(path, "r", libver="latest", swmr=True) as f:
            out.attrs.update(dict(f.attrs))
            for name in ("packing", "parameters"):
                f.copy(f[name], out, name=name)
            for stream, group in f.items():
                if stream in ("packing", "parameters"):
                    continue
                n = rows[stream] = int(min(keep_rows.get(stream, 0), group[_ROWS][()]))
                new = out.create_group(stream)
                new.create_dataset(_ROWS, data=np.int64(n))
                for col, data in group.items():
                    if col == _ROWS:
                        continue
                    coordinate = data.attrs.get("kind") == "coordinate"
                    values = data[()] if coordinate else data[:n]
                    d = new.create_dataset(col, data=values, chunks=data.chunks,
                                           maxshape=None if coordinate else data.maxshape)
                    d.attrs.update(dict(data.attrs))
        out.flush()
        os.replace(tmp, path)
        self = cls.__new__(cls)
        self.path, self.file, self._rows = path, out, rows
        self.flush_seconds = float(flush_seconds)
        self._buffer, self._pending = {}, {}
        self._last_flush = time.monotonic()
        return self

    def write_parameters(self, parameters, units=None):
        """Store run parameters as attributes of ``/parameters`` (with ``<name>_units``)."""
        group = self.file["parameters"]
        for key, value in parameters.items():
            group.attrs[key] = _encode(value)
        for key, unit in (units or {}).items():
            group.attrs[f"{key}_units"] = unit

    def declare(self, stream, coords=None, **columns):
        """Create the datasets of a stream before :meth:`start`.

        Parameters
        ----------
        stream : str
        coords : dict, optional
            Constant coordinate arrays of the stream (e.g. ``k``), ``name=(values, units)``.
        **columns
            ``column=(shape, dtype[, units])``, the shape of one row.
        """
        group = self.file.require_group(stream)
        for name, (values, units) in (coords or {}).items():
            data = group.create_dataset(name, data=np.asarray(values))
            data.attrs.update(kind="coordinate", units=units)
        for name, spec in columns.items():
            shape, dtype = tuple(spec[0]), np.dtype(spec[1])
            rows_per_chunk = max(1, min(1024, (1 << 16) // max(1, int(np.prod(shape)) * dtype.itemsize)))
            data = group.create_dataset(name, shape=(0,) + shape, maxshape=(None,) + shape,
                                        dtype=dtype, chunks=(rows_per_chunk,) + shape)
            if len(spec) > 2:
                data.attrs["units"] = spec[2]
        group.create_dataset(_ROWS, data=np.int64(0))
        self._rows[stream] = 0

    def start(self):
        """Enter SWMR mode: from here on the file is readable at every instant."""
        self.file.flush()
        self.file.swmr_mode = True

    def append(self, stream, **columns):
        """Queue one row of ``stream``; write and flush if ``flush_seconds`` have passed.

        Rows are buffered in memory and written in blocks (one resize and one write per
        column), so a report costs microseconds; at most ``flush_seconds`` of rows are
        lost in a crash.
        """
        buffer = self._buffer.setdefault(stream, {})
        for name, value in columns.items():
            buffer.setdefault(name, []).append(value)
        self._pending[stream] = self._pending.get(stream, 0) + 1
        if time.monotonic() - self._last_flush >= self.flush_seconds:
            self.flush()

    def flush(self):
        """Write the queued rows, flush them, then the row counts that make them visible."""
        if not self._pending:
            return
        for stream, k in self._pending.items():
            group = self.file[stream]
            n = self._rows[stream]
            for name, values in self._buffer[stream].items():
                data = group[name]
                data.resize(n + k, axis=0)
                data[n:n + k] = np.stack([np.asarray(v) for v in values])
                data.flush()
            self._rows[stream] = n + k
        for stream in self._pending:
            rows = self.file[stream][_ROWS]
            rows[()] = self._rows[stream]
            rows.flush()
        self._buffer.clear()
        self._pending.clear()
        self._last_flush = time.monotonic()

    def close(self):
        """Flush and close (safe to call twice)."""
        if self.file.id.valid:
            self.flush()
            self.file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def _decode(value):
    if isinstance(value, str) and value[:1] in "[{n":
        try:
            return json.loads(value)
        except ValueError:
            return value
    return value.item() if isinstance(value, np.generic) else value


def load_run(path, *, streams=None):
    """Read a run file back, while it is written or after a crash too.

    Parameters
    ----------
    path : str or Path
    streams : iterable of str, optional
        Only these streams (default: all).

    Returns
    -------
    dict
        ``{"packing": Packing, "parameters": dict, "attrs": dict,
        <stream>: {column: ndarray}}``, each stream cut to its complete rows; and
        ``"final"``: the last state (positions, velocities, time, step) of a complete run.
    """
    with h5py.File(path, "r", libver="latest", swmr=True) as f:
        if f.attrs.get("format") != RUN_FORMAT:
            raise ValueError(f"{path} is not an {RUN_FORMAT} file")
        out = {"packing": load_packing(f), "attrs": dict(f.attrs),
               "parameters": {k: _decode(v) for k, v in f["parameters"].attrs.items()}}
        if "final" in f:
            g = f["final"]
            out["final"] = dict(positions=g["positions"][()], velocities=g["velocities"][()],
                                time=float(g.attrs["time"]), step=int(g.attrs["step"]))
        for name, group in f.items():
            if (name in ("packing", "parameters", "final")
                    or (streams is not None and name not in streams)):
                continue
            n = int(group[_ROWS][()])
            out[name] = {col: (data[()] if data.attrs.get("kind") == "coordinate" else data[:n])
                         for col, data in group.items() if col != _ROWS}
    return out


def to_xarray(run, stream):
    """One stream of a loaded run as an ``xarray.Dataset`` on a ``time`` axis.

    Parameters
    ----------
    run : dict
        From :func:`load_run`.
    stream : str
        ``"bins"``, ``"thermo"``, ``"currents"``, ...

    Returns
    -------
    xarray.Dataset
        Columns with one value per row become variables on ``time``; per-row arrays get
        dimensions named ``<column>_dim<k>`` except the known ones (``bin``, ``k``,
        ``axis``).
    """
    try:
        import xarray as xr
    except ImportError as exc:  # optional dependency
        raise ImportError("to_xarray needs xarray: pip install 'openmm-granular[xarray]'") from exc
    data = dict(run[stream])
    coords = {"time": data.pop("time")}
    if "k" in data and data["k"].ndim == 1 and "j" in data:
        coords["k"] = data.pop("k")
    dims = {"count": ("bin",), "vx": ("bin",), "vy": ("bin",), "kinetic_bin": ("bin",),
            "potential_bin": ("bin",), "j": ("k", "axis"), "stress_kinetic": ("i", "j"),
            "stress_contact": ("i", "j"), "momentum": ("axis",)}
    variables = {}
    for name, values in data.items():
        extra = dims.get(name, tuple(f"{name}_dim{k}" for k in range(values.ndim - 1)))
        variables[name] = (("time",) + extra[: values.ndim - 1], values)
    return xr.Dataset(variables, coords=coords)
