"""A run file checked before it is read: damaged files give an error, never a hang.

HDF5 can loop forever on damaged metadata: a run file with 4 KB overwritten by zeros at
offset 3000 (the root group's attributes) or 20000 makes the HDF5 library spin at 100 %
CPU inside the first attribute read, in C, where no signal or thread can stop it (tried
on h5py 3 / HDF5 1.14: ``h5py.File(...).attrs[...]`` never returns).  So a file is first
read by :func:`check` in a child process, with a time limit: every group, every
attribute, every dataset's shape and each stream's row count, one part at a time, with
the child reporting each part as it finishes.  A child that fails or overruns the limit
names the part it was in; the parent has not touched the file.

Files this process wrote (a finished :class:`~.writer.RunWriter`) or already checked
are trusted while their size and modification time are unchanged, so a study that reads
back its own runs pays nothing; a file from elsewhere costs one child process (≈ 0.2 s).

:func:`salvage` copies the parts that can still be read (the packing, the parameters,
each readable stream with its complete rows) into a new run file, in a child process.

Reduced units throughout: σ, m, K, τ (nothing here reads a number).
"""

from __future__ import annotations

import json
import os
import subprocess
import sys
import time
from pathlib import Path

__all__ = ["RunFileDamaged", "check", "trust", "salvage", "CHECK_SECONDS"]

#: Longest a child process may take to read a run file's metadata, in s (a healthy
#: file of any size takes well under a second: its metadata are a few kB).
CHECK_SECONDS = float(os.environ.get("GRANULAR_CHECK_SECONDS", 5.0))
#: Longest the child checking one part of a damaged file may take, in s.
PART_SECONDS = 3.0

#: The 8-byte signature an HDF5 file starts with (HDF5 File Format Specification).
HDF5_SIGNATURE = b"\x89HDF\r\n\x1a\n"

_TRUSTED: dict[str, tuple[int, int]] = {}
#: Parts of the check that are not groups of the file.
_NOT_PARTS = ("file", "root attributes")


class RunFileDamaged(ValueError):
    """A run file that HDF5 cannot read whole; ``parts`` maps each part to ``"ok"`` or
    what went wrong with it.

    Examples
    --------
    >>> from openmm_granular.engine.runfile.integrity import RunFileDamaged
    >>> issubclass(RunFileDamaged, ValueError)
    True
    >>> RunFileDamaged("run.h5 is damaged", {"packing": "ok", "thermo": "OSError"}).parts
    {'packing': 'ok', 'thermo': 'OSError'}
    """

    def __init__(self, message, parts=None):
        super().__init__(message)
        self.parts = dict(parts or {})


def _stamp(path):
    st = os.stat(path)
    return st.st_size, st.st_mtime_ns


def trust(path):
    """Mark ``path``, as it is now, as readable without a check (a file just written).

    Examples
    --------
    A trusted file is not even opened by :func:`check` until its size or modification
    time changes (a text file here, to show it: it is no run file):

    >>> from openmm_granular.engine.runfile.integrity import RunFileDamaged, check, trust
    >>> path = getfixture("tmp_path") / "notes.txt"
    >>> _ = path.write_text("not a run file")
    >>> trust(path)
    >>> check(path)  # trusted as it is: passes unread
    >>> _ = path.write_text("changed since it was trusted")
    >>> try:
    ...     check(path)
    ... except RunFileDamaged:
    ...     print("checked again, and refused")
    checked again, and refused
    """
    try:
        _TRUSTED[str(Path(path).resolve())] = _stamp(path)
    except OSError:
        pass


# The child: prints one JSON line per part, "begin" before touching it, then "ok" or the
# error.  Only metadata are read (and each stream's scalar row count).
_CHILD = r"""
import json, sys
import h5py

def say(**kw):
    print(json.dumps(kw), flush=True)

path, only = sys.argv[1], sys.argv[2:]
say(part="file", state="begin")
try:
    f = h5py.File(path, "r", libver="latest", swmr=True)
    names = list(f)
except Exception as exc:
    say(part="file", state=f"{type(exc).__name__}: {exc}")
    sys.exit(0)
say(part="file", state="ok", names=names)
for name in [] if only == ["@root"] else only or names:
    say(part=name, state="begin")
    try:
        group = f[name]
        for key in group.attrs:
            group.attrs[key]
        def visit(sub, obj):
            for key in obj.attrs:
                obj.attrs[key]
            if isinstance(obj, h5py.Dataset):
                obj.shape
                if sub == "rows":
                    obj[()]
        if isinstance(group, h5py.Group):
            group.visititems(visit)
        say(part=name, state="ok")
    except Exception as exc:
        say(part=name, state=f"{type(exc).__name__}: {exc}")
if only and only != ["@root"]:
    sys.exit(0)
say(part="root attributes", state="begin")  # last: if they loop, the rest is known
try:
    for key in f.attrs:
        f.attrs[key]
    say(part="root attributes", state="ok")
except Exception as exc:
    say(part="root attributes", state=f"{type(exc).__name__}: {exc}")
"""


def _run_children(code, arglists, timeout):
    """Run ``code`` in one child Python per argument list, side by side; each child's
    (stdout lines, timed out)."""
    processes = [subprocess.Popen([sys.executable, "-c", code, *map(str, args)],
                                  stdout=subprocess.PIPE, stderr=subprocess.DEVNULL,
                                  text=True) for args in arglists]
    deadline = time.monotonic() + timeout
    out = []
    for process in processes:
        try:
            stdout, _ = process.communicate(timeout=max(0.0, deadline - time.monotonic()))
            out.append((stdout.splitlines(), False))
        except subprocess.TimeoutExpired:
            process.kill()
            stdout, _ = process.communicate()
            out.append((stdout.splitlines(), True))
    return out


def _run_child(code, args, timeout):
    """Run ``code`` in a child Python; (stdout lines, timed out)."""
    return _run_children(code, [args], timeout)[0]


def _read(lines, timed_out, timeout):
    """The parts a checking child reported, and the file's group names."""
    parts, names, current = {}, [], None
    for line in lines:
        try:
            record = json.loads(line)
        except ValueError:
            continue
        if record["state"] == "begin":
            current = record["part"]
            continue
        parts[record["part"]] = record["state"]
        names = record.get("names", names)
        current = None
    if timed_out and current is not None:
        parts[current] = (f"HDF5 did not finish reading it within {timeout:g} s (it loops "
                          f"on damaged metadata)")
    return parts, names


def check(path, *, timeout=None):
    """Check that HDF5 can read a run file's every part, in a child process.

    Parameters
    ----------
    path : str or Path
    timeout : float, optional
        Seconds the child may take (default :data:`CHECK_SECONDS`).

    Raises
    ------
    FileNotFoundError
        No such file.
    RunFileDamaged
        Not an HDF5 file, or a part that HDF5 cannot read or reads forever; the message
        names the part and what is still readable, and ``parts`` has them all.

    Examples
    --------
    A run file this process wrote is trusted (no child process); a file that is not
    HDF5 is refused from its first bytes:

    >>> import openmm_granular as g
    >>> from openmm_granular.engine.runfile.integrity import RunFileDamaged, check
    >>> path = getfixture("tmp_path") / "run.h5"
    >>> _ = g.run_impulse(g.hexagonal(10, 4), steps=20, platform="Reference", output=path)
    >>> check(path) is None
    True
    >>> text = getfixture("tmp_path") / "notes.txt"
    >>> _ = text.write_text("not a run file")
    >>> try:
    ...     check(text)
    ... except RunFileDamaged as error:
    ...     print(isinstance(error, ValueError), "not an HDF5 file" in str(error))
    True True
    """
    path = Path(path)
    if not path.is_file():
        raise FileNotFoundError(f"run file {path} does not exist")
    key = str(path.resolve())
    if _TRUSTED.get(key) == _stamp(path):
        return
    with open(path, "rb") as f:
        head = f.read(8)
    if head != HDF5_SIGNATURE:
        raise RunFileDamaged(f"{path} is not an HDF5 file (its first bytes are {head!r}, "
                             f"not HDF5's signature): not a run file, or damaged at its start")
    timeout = CHECK_SECONDS if timeout is None else float(timeout)
    parts, names = _read(*_run_child(_CHILD, [path], timeout), timeout)
    if any(v != "ok" for v in parts.values()) and names:
        # a part that loops hides every part after it: each unknown part in a child of
        # its own, side by side, to tell what is still readable
        unknown = [n for n in names if n not in parts] + (
            ["@root"] if "root attributes" not in parts else [])
        short = min(timeout, PART_SECONDS)
        for result in _run_children(_CHILD, [[path, n] for n in unknown], short):
            parts.update(_read(*result, short)[0])
    bad = {k: v for k, v in parts.items() if v != "ok"}
    if not parts:
        bad = {"file": "the checking process failed before reading anything"}
    if bad:
        readable = [k for k, v in parts.items() if v == "ok" and k not in _NOT_PARTS]
        rebuild = {"packing", "parameters"} <= set(readable)
        raise RunFileDamaged(
            f"{path} is damaged: " + "; ".join(f"{k}: {v}" for k, v in bad.items())
            + (f".  Still readable: {', '.join(readable)}" if readable else "")
            + (" (openmm_granular.engine.runfile.integrity.salvage copies them into a new run "
               "file)" if rebuild else ""), parts)
    _TRUSTED[key] = _stamp(path)


_SALVAGE = r"""
import sys
import h5py
import numpy as np

source, target, parts = sys.argv[1], sys.argv[2], sys.argv[3].split(",")
with h5py.File(source, "r", libver="latest", swmr=True) as f, h5py.File(target, "w") as out:
    out.attrs.update(dict(format="openmm-granular run", format_version=2,
                          program="openmm-granular", salvaged_from=str(source)))
    for name in parts:
        if name in ("packing", "parameters", "final"):
            f.copy(f[name], out, name=name)
            print(name, flush=True)
            continue
        group, new = f[name], out.create_group(name)
        n = int(group["rows"][()])
        new.create_dataset("rows", data=np.int64(n))
        for col, data in group.items():
            if col == "rows":
                continue
            coordinate = data.attrs.get("kind") == "coordinate"
            d = new.create_dataset(col, data=data[()] if coordinate else data[:n])
            d.attrs.update(dict(data.attrs))
        print(name, flush=True)
"""


def salvage(path, target, *, timeout=None):
    """Copy the readable parts of a damaged run file into a new one (in a child process).

    Parameters
    ----------
    path : str or Path
        The damaged run file.
    target : str or Path
        The new file (refused if it exists).
    timeout : float, optional
        Seconds the copy may take (default: 10 × :data:`CHECK_SECONDS`).

    Returns
    -------
    list of str
        The parts copied (``packing``, ``parameters``, ``final`` if readable, and every
        readable stream; the salvaged run is not marked complete, and records its source
        in the root attribute ``salvaged_from``).

    Raises
    ------
    RunFileDamaged
        When nothing is readable, or the packing or the parameters are not.

    Examples
    --------
    A readable run file needs no salvage, and a file with no packing and parameters
    cannot give one:

    >>> import openmm_granular as g
    >>> from openmm_granular.engine.runfile.integrity import RunFileDamaged, salvage
    >>> tmp = getfixture("tmp_path")
    >>> _ = g.run_impulse(g.hexagonal(10, 4), steps=20, platform="Reference",
    ...                   output=tmp / "run.h5")
    >>> try:
    ...     salvage(tmp / "run.h5", tmp / "copy.h5")
    ... except ValueError as error:
    ...     print(str(error).endswith("nothing to salvage"))
    True
    >>> _ = (tmp / "notes.txt").write_text("not a run file")
    >>> try:
    ...     salvage(tmp / "notes.txt", tmp / "copy.h5")
    ... except RunFileDamaged as error:
    ...     print(str(error).split(": ", 1)[1])
    its packing and parameters cannot be read, so no run can be rebuilt from it
    >>> (tmp / "copy.h5").exists()
    False
    """
    path, target = Path(path), Path(target)
    if target.exists():
        raise FileExistsError(f"{target} exists; salvage writes a new file")
    try:
        check(path)
        parts = None
    except RunFileDamaged as exc:
        parts = [k for k, v in exc.parts.items() if v == "ok" and k not in _NOT_PARTS]
    if parts is None:
        raise ValueError(f"{path} is readable as it is: nothing to salvage")
    missing = {"packing", "parameters"} - set(parts)
    if missing:
        raise RunFileDamaged(f"{path}: its {' and '.join(sorted(missing))} cannot be read, "
                             f"so no run can be rebuilt from it")
    timeout = 10 * CHECK_SECONDS if timeout is None else float(timeout)
    lines, timed_out = _run_child(_SALVAGE, [path, target, ",".join(parts)], timeout)
    copied = [line.strip() for line in lines if line.strip()]
    if timed_out or not copied:
        Path(target).unlink(missing_ok=True)
        raise RunFileDamaged(f"{path}: the copy of its readable parts failed "
                             f"({'timed out' if timed_out else 'no part copied'})")
    return copied
