"""What every protocol script shares: parameter files, the command line, JSON summaries.

A protocol's parameter file is TOML with one table per part of the protocol and a
``quick`` table of overrides for ``--quick`` (same code path, smaller sizes).  Every key
is checked against the protocol's schema before anything runs: an unknown key, a wrong
type or a missing key is an error that names it.

Reduced units throughout (σ, m, K, τ); each parameter file says so.
"""

from __future__ import annotations

import argparse
import functools
import json
import tomllib
from pathlib import Path

import numpy as np

__all__ = ["load_parameters", "parser", "write_summary", "output_name", "say",
           "code_fingerprint"]


@functools.lru_cache(maxsize=1)
def code_fingerprint():
    """A digest of the package's own source (its Python modules and C++ plugin).

    Written into every summary: a summary made by other code is not taken as done by
    ``openmm-granular reproduce`` (its runs are reused; the analysis is made again).
    """
    import hashlib

    root = Path(__file__).resolve().parent
    digest = hashlib.sha256()
    for path in sorted([*root.glob("*.py"), *root.glob("cpp/*")]):
        if path.is_file():
            digest.update(path.relative_to(root).as_posix().encode() + b"\0")
            digest.update(path.read_bytes())
    return digest.hexdigest()[:16]


def load_parameters(path, keys, *, table, quick=False, quick_table="quick"):
    """One table of a parameter file, updated by its quick table, checked key by key.

    Parameters
    ----------
    path : str or Path
        The TOML file.
    keys : dict
        ``{key: type}`` of the table (``float`` accepts integers; ``list`` any array).
    table : str
        The table to read.
    quick : bool
        Apply the ``quick_table`` overrides.
    quick_table : str
        Name of the overrides table.

    Returns
    -------
    dict
        A ``platform`` key of ``"auto"`` is replaced by the platform it stands for
        (:func:`openmm_granular.system.platform_name`).
    """
    with open(path, "rb") as f:
        config = tomllib.load(f)
    if table not in config:
        raise ValueError(f"{path}: no table [{table}]")
    p = dict(config[table])
    if quick:
        p.update(config.get(quick_table, {}))
    for key, value in p.items():
        if key not in keys:
            raise ValueError(f"{path}: unknown key {key!r} in [{table}]; known: {sorted(keys)}")
        if keys[key] is float and isinstance(value, int) and not isinstance(value, bool):
            p[key] = value = float(value)
        if not isinstance(value, keys[key]) or (keys[key] is int and isinstance(value, bool)):
            raise ValueError(f"{path}: key {key!r} must be {keys[key].__name__}, got {value!r}")
    missing = set(keys) - set(p)
    if missing:
        raise ValueError(f"{path}: missing keys {sorted(missing)} in [{table}]")
    if "platform" in p:  # "auto" becomes the platform it stands for here, as runs record it
        from .system import platform_name

        p["platform"] = platform_name(p["platform"])
    return p


def parser(doc, config, out, *, quick_help="smaller sizes and fewer seeds, same code path"):
    """The command line every protocol takes: ``--quick``, ``--config FILE``, ``--out DIR``."""
    p = argparse.ArgumentParser(description=doc.split("\n\n")[0])
    p.add_argument("--quick", action="store_true", help=quick_help)
    p.add_argument("--config", type=Path, default=config, help="parameter file (TOML)")
    p.add_argument("--out", type=Path, default=Path(out), help="output folder")
    return p


def say(message):
    """A progress line on stderr, with the wall-clock time (protocols run for hours)."""
    import sys
    import time

    print(f"[{time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)


def output_name(protocol, quick):
    """``<protocol>`` or ``<protocol>-quick``: the stem of every file a protocol writes."""
    return f"{protocol}-quick" if quick else protocol


def _plain(value):
    if isinstance(value, dict):
        return {str(k): _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    if isinstance(value, np.ndarray):
        return _plain(value.tolist())
    if isinstance(value, np.generic):
        return value.item()
    if isinstance(value, float) and not np.isfinite(value):
        return None  # JSON has no NaN; null reads back as "not measured"
    if isinstance(value, Path):
        return str(value)
    return value


def write_summary(path, summary):
    """Write a protocol summary as JSON (numpy numbers made plain, NaN as null).

    Written to a temporary file and renamed: a summary that exists is complete (the
    protocol's last output, which ``openmm-granular reproduce`` takes as "done" when its
    ``code`` is today's :func:`code_fingerprint`).
    """
    import os

    path = Path(path)
    summary = dict(summary, code=code_fingerprint())
    partial = path.with_name(path.name + ".partial")
    partial.write_text(json.dumps(_plain(summary), indent=2, allow_nan=False) + "\n")
    os.replace(partial, path)
    return path
