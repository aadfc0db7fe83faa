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

Writers are plain classes usable without OpenMM; reporters only feed them.  The writer
closes a run with :meth:`RunWriter.finish` (``/final``, then ``complete``); readers use
:class:`RunFile` (a context manager: slices of a stream, the final state) or
:func:`load_run` (everything, as a :class:`Run`).
"""

from __future__ import annotations

import json
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import h5py
import numpy as np

from .. import __version__
from .packing import load_packing, save_packing

__all__ = ["Run", "RunFile", "RunWriter", "MemoryWriter", "load_run", "to_xarray",
           "checkpoint_path", "RUN_FORMAT"]

RUN_FORMAT = "openmm-granular run"
RUN_FORMAT_VERSION = 2

#: Default longest time between two flushes of a run file, in wall-clock seconds.
FLUSH_SECONDS = 2.0

_ROWS = "rows"
#: Groups of a run file that are not streams.
_META = ("packing", "parameters", "final")


def checkpoint_path(output):
    """The OpenMM checkpoint beside a run file: ``<output>.chk``."""
    output = Path(output)
    return output.with_name(output.name + ".chk")


@dataclass
class Run:
    """One impulse run: its packing, parameters, streams and final state.

    What :func:`~openmm_granular.engine.run.run_impulse` returns and :func:`load_run`
    reads back.  ``run["bins"]``, ``run["packing"]``, ``run["parameters"]``,
    ``run["final"]``, ``run["attrs"]`` and ``"currents" in run`` also work (the dict a
    run file was read into before 0.2).

    Attributes
    ----------
    packing : Packing
    parameters : dict
        Every run parameter (``dt`` in τ, ``impact_speed`` in σ/τ, ...; see
        :class:`~openmm_granular.engine.run.RunSpec`).
    streams : dict
        ``{"bins": {...}, "thermo": {...}, "currents": {...}}`` of numpy arrays, one row
        per report (see the reporters).
    final : dict or None
        ``positions`` (σ), ``velocities`` (σ/τ, synchronous), ``time`` (τ), ``step`` of
        the last step of a complete run: where a follow-up experiment (a strain) starts.
    path : str or None
        The run file, if there is one.
    attrs : dict
        The file's root attributes (``format``, ``version``, ``complete``, ...).
    wall_seconds : float
        Wall-clock time of the integration (0 for a run read from a file).
    """

    packing: object
    parameters: dict
    streams: dict
    final: dict | None = None
    path: str | None = None
    attrs: dict = field(default_factory=dict)
    wall_seconds: float = 0.0

    @property
    def complete(self) -> bool:
        """Whether the run reached its planned end."""
        return bool(self.attrs.get("complete"))

    @property
    def bins(self):
        """The :class:`~openmm_granular.engine.impulse.Bins` of the profiles."""
        from .impulse import Bins

        p = self.parameters
        return Bins(p["bin_origin"], p["bin_width"], p["bin_count"])

    @property
    def max_overlap(self) -> float:
        """Largest δ/σ seen at any report."""
        return float(np.max(self.streams["thermo"]["max_overlap"]))

    @property
    def energy_drift(self) -> float:
        """Largest |E(t) - E(0)| / |E(0)| over the reports."""
        return float(np.max(np.abs(self.streams["thermo"]["drift"])))

    def summary(self) -> str:
        """One line: size, time, energy drift, largest overlap, speed."""
        p = self.parameters
        return (f"N={self.packing.n} U_p={p['impact_speed']:g} dt={p['dt']:.4g} "
                f"steps={p['steps']} t={p['steps'] * p['dt']:.4g} platform={p['platform']}"
                f"/{p['precision']} force={p.get('contact_force', 'custom')} "
                f"|dE/E|max={self.energy_drift:.2e} "
                f"max δ/σ={self.max_overlap:.3g} wall={self.wall_seconds:.1f}s"
                + (f" -> {self.path}" if self.path else ""))

    # the mapping of a run file read before 0.2
    def _meta(self):
        meta = dict(packing=self.packing, parameters=self.parameters, attrs=self.attrs)
        if self.final is not None:
            meta["final"] = self.final
        return meta

    def __getitem__(self, name):
        if name in self.streams:
            return self.streams[name]
        return self._meta()[name]

    def __contains__(self, name):
        return name in self.streams or name in self._meta()

    def keys(self):
        return list(self._meta()) + list(self.streams)

    def items(self):
        return [(k, self[k]) for k in self.keys()]

    def get(self, name, default=None):
        return self[name] if name in self else default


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

    def finish(self, final):
        self.final = final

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
        import openmm  # its version is recorded; reading a run file needs no OpenMM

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

    def finish(self, final):
        """Close a run that reached its end: ``/final`` (the last state), then ``complete``.

        Parameters
        ----------
        final : dict
            ``positions`` (σ) and ``velocities`` (σ/τ, synchronous) arrays, ``time`` (τ)
            and ``step`` of the last step.
        """
        self.flush()
        self.file.close()  # SWMR allows no new objects: finish in a plain session
        with h5py.File(self.path, "r+") as f:
            group = f.require_group("final")
            for name in ("positions", "velocities"):
                if name in group:
                    del group[name]
                group.create_dataset(name, data=final[name])
                group[name].attrs["units"] = "sigma" if name == "positions" else "sigma/tau"
            group.attrs["time"], group.attrs["step"] = final["time"], final["step"]
            f.attrs["complete"] = True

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


class RunFile:
    """A run file opened for reading: while it is written, after a crash, or complete.

    A context manager (the file stays open inside ``with``); the reads are cut to each
    stream's complete rows, so a file killed mid-run reads as the run up to its last
    flush.

    Parameters
    ----------
    path : str or Path

    Raises
    ------
    FileNotFoundError
        No such file.
    ValueError
        A file that is not an openmm-granular run file (or not HDF5 at all).

    Examples
    --------
    >>> import openmm_granular as g
    >>> path = getfixture("tmp_path") / "run.h5"
    >>> _ = g.run_impulse(g.hexagonal(20, 4), steps=100, platform="Reference", output=path)
    >>> with g.RunFile(path) as f:
    ...     print(f.complete, f.streams, f.stream("bins", rows=slice(0, 2))["vx"].shape[0])
    True ('bins', 'thermo') 2
    """

    def __init__(self, path):
        self.path = Path(path)
        if not self.path.is_file():
            raise FileNotFoundError(f"run file {self.path} does not exist")
        try:
            self.file = h5py.File(self.path, "r", libver="latest", swmr=True)
        except OSError as exc:
            raise ValueError(f"{self.path} is not a readable HDF5 run file: {exc}") from None
        if self.file.attrs.get("format") != RUN_FORMAT:
            self.file.close()
            raise ValueError(f"{self.path} is not an {RUN_FORMAT} file")

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()

    def close(self):
        """Close the file (safe to call twice)."""
        if self.file.id.valid:
            self.file.close()

    @property
    def attrs(self) -> dict:
        """The root attributes (format, versions, ``complete``)."""
        return dict(self.file.attrs)

    @property
    def complete(self) -> bool:
        """Whether the run reached its end (the writer's :meth:`RunWriter.finish`)."""
        return bool(self.file.attrs.get("complete"))

    @property
    def parameters(self) -> dict:
        """Every run parameter (and ``<name>_units``)."""
        return {k: _decode(v) for k, v in self.file["parameters"].attrs.items()}

    @property
    def packing(self):
        """The :class:`~openmm_granular.engine.packing.Packing` the run started from."""
        return load_packing(self.file)

    @property
    def streams(self) -> tuple:
        """The names of the streams in the file."""
        return tuple(name for name in self.file if name not in _META)

    def rows(self, stream) -> int:
        """How many complete rows ``stream`` has."""
        return int(self.file[stream][_ROWS][()])

    def stream(self, name, *, rows=slice(None), columns=None):
        """Columns of one stream, cut to its complete rows, then to ``rows``.

        Parameters
        ----------
        name : str
            ``"bins"``, ``"thermo"``, ``"currents"``, ...
        rows : slice
            Rows to read (of the complete ones).
        columns : iterable of str, optional
            Only these (default all; coordinates such as ``k`` are read whole).
        """
        group = self.file[name]
        n = int(group[_ROWS][()])
        start, stop, step = rows.indices(n)
        out = {}
        for col, data in group.items():
            if col == _ROWS or (columns is not None and col not in columns):
                continue
            out[col] = (data[()] if data.attrs.get("kind") == "coordinate"
                        else data[start:stop:step])
        return out

    @property
    def final(self):
        """The last state of a complete run (``positions``, ``velocities``, ``time``,
        ``step``), or None."""
        if "final" not in self.file:
            return None
        g = self.file["final"]
        return dict(positions=g["positions"][()], velocities=g["velocities"][()],
                    time=float(g.attrs["time"]), step=int(g.attrs["step"]))

    def read(self, streams=None):
        """Everything (or only the named ``streams``) as a :class:`Run`."""
        names = [s for s in self.streams if streams is None or s in streams]
        return Run(self.packing, self.parameters, {s: self.stream(s) for s in names},
                   final=self.final, path=str(self.path), attrs=self.attrs)

    @classmethod
    def read_path(cls, path, streams=None):
        """:meth:`read` of the file at ``path``."""
        with cls(path) as f:
            return f.read(streams)


def load_run(path, *, streams=None):
    """Read a run file back, while it is written or after a crash too.

    Parameters
    ----------
    path : str or Path
    streams : iterable of str, optional
        Only these streams (default: all).

    Returns
    -------
    Run
        Each stream cut to its complete rows; ``final`` the last state of a complete
        run.  ``run["bins"]``, ``run["packing"]``, ... read as the dict of before 0.2.
    """
    return RunFile.read_path(path, streams)


def to_xarray(run, stream):
    """One stream of a loaded run as an ``xarray.Dataset`` on a ``time`` axis.

    Parameters
    ----------
    run : Run
        From :func:`load_run` (or ``run_impulse``).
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
