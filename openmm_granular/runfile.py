"""The run file: one HDF5 file per run, streams appended while the run goes.

Layout (see ``docs/run-format.md``)::

    /                 attrs: format, format_version, program, version, openmm_version
    /packing          the Packing (openmm_granular.packing.save_packing)
    /parameters       attrs: every run parameter; attrs "<name>_units" give units
    /<stream>/<col>   one group per stream, each column a chunked, resizable dataset
                      along its first axis (one row per report), flushed every report

Writers are plain classes usable without OpenMM; reporters only feed them.
"""

from __future__ import annotations

import json
from pathlib import Path

import h5py
import numpy as np
import openmm

from . import __version__
from .packing import load_packing, save_packing

__all__ = ["RunWriter", "MemoryWriter", "load_run", "RUN_FORMAT"]

RUN_FORMAT = "openmm-granular run"
RUN_FORMAT_VERSION = 1


class MemoryWriter:
    """Collects streams in memory, with the same ``append`` interface as :class:`RunWriter`."""

    def __init__(self):
        self.streams: dict[str, dict[str, list]] = {}
        self.parameters: dict = {}

    def write_parameters(self, parameters, units=None):
        self.parameters.update(parameters)

    def append(self, stream, **columns):
        table = self.streams.setdefault(stream, {})
        for name, value in columns.items():
            table.setdefault(name, []).append(np.asarray(value))

    def arrays(self):
        """The streams as ``{stream: {column: ndarray}}`` (rows stacked on axis 0)."""
        return {s: {c: np.stack(v) for c, v in cols.items()} for s, cols in self.streams.items()}

    def close(self):
        pass


class RunWriter:
    """Writes a run file; every ``append`` extends the stream's datasets and flushes.

    Parameters
    ----------
    path : str or Path
        File to create.
    packing : Packing
        Stored under ``/packing``.
    overwrite : bool
        Replace an existing file (default: refuse, so a finished run is never lost).
    """

    def __init__(self, path, packing, *, overwrite=False):
        self.path = Path(path)
        self.file = h5py.File(self.path, "w" if overwrite else "w-")
        self.file.attrs.update(format=RUN_FORMAT, format_version=RUN_FORMAT_VERSION,
                               program="openmm-granular", version=__version__,
                               openmm_version=openmm.__version__)
        save_packing(packing, self.file)
        self.file.create_group("parameters")
        self.file.flush()

    def write_parameters(self, parameters, units=None):
        """Store run parameters as attributes of ``/parameters`` (with ``<name>_units``)."""
        group = self.file["parameters"]
        for key, value in parameters.items():
            group.attrs[key] = json.dumps(value) if isinstance(value, (dict, list, tuple)) or value is None else value
        for key, unit in (units or {}).items():
            group.attrs[f"{key}_units"] = unit
        self.file.flush()

    def append(self, stream, **columns):
        """Append one row to each column of ``stream`` and flush."""
        group = self.file.require_group(stream)
        for name, value in columns.items():
            value = np.asarray(value)
            if name not in group:
                group.create_dataset(name, shape=(0,) + value.shape, dtype=value.dtype,
                                     maxshape=(None,) + value.shape, chunks=(64,) + value.shape)
            data = group[name]
            data.resize(data.shape[0] + 1, axis=0)
            data[-1] = value
        self.file.flush()

    def close(self):
        if self.file.id.valid:
            self.file.close()

    def __enter__(self):
        return self

    def __exit__(self, *exc):
        self.close()


def load_run(path):
    """Read a run file back.

    Parameters
    ----------
    path : str or Path

    Returns
    -------
    dict
        ``{"packing": Packing, "parameters": dict, "attrs": dict, <stream>: {col: ndarray}}``.
    """
    with h5py.File(path, "r") as f:
        if f.attrs.get("format") != RUN_FORMAT:
            raise ValueError(f"{path} is not an {RUN_FORMAT} file")
        out = {"packing": load_packing(f), "attrs": dict(f.attrs),
               "parameters": dict(f["parameters"].attrs)}
        for name, group in f.items():
            if name in ("packing", "parameters"):
                continue
            out[name] = {col: group[col][()] for col in group}
    return out
