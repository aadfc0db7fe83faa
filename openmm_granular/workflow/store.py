"""One store for every product: keyed by what made it, published atomically, reused on a match.

A product (a packing, a run file, a strain record, a summary) is made by code from
parameters and from other products.  Its :class:`Key` is a digest of

* its ``kind`` (``"packing"``, ``"run"``, ``"strain"``, ``"summary"``, ...),
* its full parameters (canonical JSON: floats written exactly, keys sorted),
* the keys of its inputs (the packing a run starts from, the run a strain continues),
* the source of the code that makes it: the module named, and every module of this
  package that it imports, transitively (:func:`code_digest`),
* the versions of the libraries that compute with it (OpenMM, numpy, scipy, numba, h5py)
  and the flags of the native plugin's build (:func:`library_versions`): an upgrade, or
  a plugin built for this CPU, makes the products anew.

A product lives at ``<root>/<kind>/<label>-<digest>.<ext>`` beside a ``.json`` record of
its key's ingredients; it is written to a temporary name in the same folder and renamed
once complete (``os.replace`` is atomic on POSIX), so a product that exists is complete.
:meth:`Store.fetch` reuses a product only when its key matches and makes it otherwise,
and the log says which.

One writer per product: its making holds an exclusive lock (``flock`` on
``<label>-<digest><ext>.lock`` beside it) from the first byte to its publication, so a
second process (or worker) asking for it waits, says so, and then reuses it.  The record
of a product holds its size and SHA-256, checked whenever it is reused: a product whose
bytes changed, or that cannot be loaded, is set aside under ``<root>/damaged/`` (kept for
inspection) and made again, and the log says which and why.

Reduced units throughout (σ, m, K, τ) in every parameter.
"""

from __future__ import annotations

import ast
import contextlib
import functools
import hashlib
import json
import logging
import math
import os
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

from ..engine.law import nativebuild

try:  # POSIX; elsewhere one writer per product is the user's to ensure
    import fcntl
except ImportError:  # pragma: no cover - not POSIX
    fcntl = None

__all__ = ["Key", "Store", "code_digest", "canonical", "file_digest",
           "check_writable", "library_versions", "LIBRARIES"]

#: Length of the digest in file names (hex characters; 64 bits).
DIGEST_LENGTH = 16
_PACKAGE = "openmm_granular"
_ROOT = Path(__file__).resolve().parents[1]
#: The libraries whose versions are part of every key (distribution names).
LIBRARIES = ("openmm", "numpy", "scipy", "numba", "h5py")
_log = logging.getLogger(__name__)


def check_writable(folder, what="--out"):
    """Refuse an output folder that cannot be written, before anything is computed.

    The folder need not exist: the nearest folder above it that does must be a folder
    in which a file can be created (tried, then removed: permissions alone do not tell a
    read-only file system, nor anything for root).  Nothing is left behind.

    Parameters
    ----------
    folder : str or Path
    what : str
        How the caller names the folder in the message (an option, a spec key).

    Raises
    ------
    ValueError
        Naming ``what``, the folder and the reason: a file where a folder is needed, a
        read-only file system, no permission.
    """
    import errno
    import tempfile

    folder = Path(folder)
    if folder.exists() and not folder.is_dir():
        raise ValueError(f"{what} {folder} is a file, not a folder")
    base = folder
    while not base.exists() and base != base.parent:  # "." of a deleted cwd ends it
        base = base.parent
    if not base.is_dir():
        raise ValueError(f"{what} {folder}: {base} is "
                         f"{'a file, not a folder' if base.exists() else 'missing'}")
    try:
        with tempfile.TemporaryFile(dir=base, prefix=".granular-probe-"):
            pass
    except OSError as exc:
        reason = ("a read-only file system" if exc.errno == errno.EROFS else
                  exc.strerror or type(exc).__name__)
        raise ValueError(f"{what} {folder}: cannot write in {base} ({reason})") from None


def file_digest(path):
    """The SHA-256 of a file's bytes (hex), read in 1 MiB blocks."""
    digest = hashlib.sha256()
    with open(path, "rb") as f:
        for block in iter(lambda: f.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def canonical(value):
    """``value`` as plain JSON types, for a digest: numpy made plain, floats exact.

    Floats are written with ``float.hex`` (exact, so 0.1 + 0.2 and 0.3 differ), arrays as
    the digest of their bytes with dtype and shape, paths as strings; dict keys sorted by
    ``json.dumps``.
    """
    if isinstance(value, dict):
        return {str(k): canonical(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [canonical(v) for v in value]
    if isinstance(value, np.ndarray):
        data = np.ascontiguousarray(value)
        return dict(array=hashlib.sha256(data.tobytes()).hexdigest(), dtype=str(data.dtype),
                    shape=list(data.shape))
    if isinstance(value, np.generic):
        return canonical(value.item())
    if isinstance(value, bool) or value is None or isinstance(value, (int, str)):
        return value
    if isinstance(value, float):
        return value.hex() if math.isfinite(value) else repr(value)
    if isinstance(value, Path):
        return str(value)
    raise TypeError(f"{type(value).__name__} {value!r} cannot be part of a product's key")


def _module_path(name):
    """The source file of a module of this package (None outside it)."""
    if name != _PACKAGE and not name.startswith(_PACKAGE + "."):
        return None
    parts = name.split(".")[1:]
    base = _ROOT.joinpath(*parts) if parts else _ROOT
    if base.with_suffix(".py").is_file():
        return base.with_suffix(".py")
    if (base / "__init__.py").is_file():
        return base / "__init__.py"
    return None


def _imports(path, module):
    """Every module of this package that the source at ``path`` imports (any depth)."""
    tree = ast.parse(Path(path).read_text(), filename=str(path))
    package = module if Path(path).name == "__init__.py" else module.rpartition(".")[0]
    found = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            found.update(a.name for a in node.names)
        elif isinstance(node, ast.ImportFrom):
            if node.level:
                base = package.split(".")
                base = base[:len(base) - node.level + 1]
                prefix = ".".join(base + ([node.module] if node.module else []))
            else:
                prefix = node.module or ""
            found.add(prefix)
            found.update(f"{prefix}.{a.name}" for a in node.names)
    return {n for n in found if _module_path(n) is not None}


def _source(module):
    """The source file of any importable module (this package's, or one of a user's)."""
    path = _module_path(module)
    if path is None:
        import importlib.util

        spec = importlib.util.find_spec(module)
        if spec is None or not spec.origin or not spec.origin.endswith(".py"):
            raise ValueError(f"code={module!r} is not an importable Python module")
        path = Path(spec.origin)
    return path


def _closure(module, path=None):
    """``{module: source file}`` of a module and every package module it imports."""
    path = Path(path) if path else _source(module)
    seen, todo = {}, [(module, path)]
    while todo:
        name, file = todo.pop()
        if name in seen:
            continue
        seen[name] = file
        todo.extend((m, _module_path(m)) for m in _imports(file, name) if m not in seen)
    return seen


def code_digest(*modules, files=()):
    """A digest of the source of ``modules`` and of every package module they import.

    Parameters
    ----------
    *modules : str
        Dotted names of modules (``"openmm_granular.engine.model.jamming"``, or a module of
        one's own: a protocol being developed, a test's stub); the package modules they
        import are followed, others (numpy, OpenMM) are not.
    files : sequence of (str, str or Path)
        ``(module name, source file)`` pairs of code that is not importable by name.

    Returns
    -------
    str
        Hex digest over the sorted module names and their source bytes; the C++ of the
        native plugin is included whenever ``openmm_granular.engine.law.plugin`` is.
    """
    sources = {}
    for name in modules:
        sources.update(_closure(name))
    for name, path in files:
        sources.update(_closure(name, str(Path(path).resolve())))
    digest = hashlib.sha256()
    for name in sorted(sources):
        digest.update(name.encode() + b"\0" + Path(sources[name]).read_bytes() + b"\0")
    if f"{_PACKAGE}.engine.law.plugin" in sources:  # the plugin's sources, as its build
        digest.update(b"cpp\0" + nativebuild.sources_digest().encode())
    return digest.hexdigest()


@functools.lru_cache(maxsize=None)
def library_versions():
    """The versions of :data:`LIBRARIES` installed here and the flags the native plugin is
    built with (``"portable"``, or ``"native"`` under ``$GRANULAR_NATIVE``).

    Returns
    -------
    dict
        Distribution name to version (None where it is not installed), and ``"plugin"``.

    Examples
    --------
    >>> versions = library_versions()
    >>> sorted(versions) == sorted(LIBRARIES + ("plugin",)), versions["plugin"] in (
    ...     "portable", "native")
    (True, True)
    """
    from importlib.metadata import PackageNotFoundError, version

    versions = {}
    for name in LIBRARIES:
        try:
            versions[name] = version(name)
        except PackageNotFoundError:
            versions[name] = None
    versions["plugin"] = "native" if nativebuild.native_requested() else "portable"
    return versions


@dataclass(frozen=True)
class Key:
    """What made a product: its kind, parameters, inputs and code, and their digest.

    Attributes
    ----------
    kind : str
        The kind of product (a folder of the store).
    label : str
        A readable stem for its file name (not part of the digest).
    params : dict
        Its full parameters (JSON-ready after :func:`canonical`).
    inputs : tuple of str
        The digests of the products it is made from.
    code : str
        :func:`code_digest` of the code that makes it.
    libraries : dict
        The versions of the libraries it is computed with (default
        :func:`library_versions`, this environment's).
    """

    kind: str
    label: str
    params: dict = field(default_factory=dict)
    inputs: tuple = ()
    code: str = ""
    libraries: dict = field(default_factory=lambda: dict(library_versions()))

    @functools.cached_property
    def record(self):
        """The JSON-ready ingredients of the key (kind, params, inputs, code, libraries)."""
        return dict(kind=self.kind, params=canonical(self.params), inputs=list(self.inputs),
                    code=self.code, libraries=dict(sorted(self.libraries.items())))

    @functools.cached_property
    def digest(self):
        """The hex digest of :attr:`record`: equal keys, equal digests."""
        text = json.dumps(self.record, sort_keys=True, separators=(",", ":"))
        return hashlib.sha256(text.encode()).hexdigest()

    def differences(self, other):
        """The ingredients that differ from ``other`` (a record dict), for the log."""
        mine = self.record
        if not isinstance(other, dict):
            return ["no key"]
        out = [name for name in ("kind", "inputs", "code", "libraries")
               if other.get(name) != mine[name]]
        theirs = other.get("params", {}) if isinstance(other.get("params"), dict) else {}
        out += [f"params.{k}" for k in sorted(set(mine["params"]) | set(theirs))
                if mine["params"].get(k) != theirs.get(k)]
        return out


class Store:
    """The products of one output folder, under ``root``.

    Parameters
    ----------
    root : str or Path
        The store's folder (made on first use).
    log : callable, optional
        Called with one line per product fetched ("reused ..." or "making ...", and
        the waits and damaged files); default: the ``INFO`` records of the logger
        ``openmm_granular.workflow.store`` (:mod:`.messages`).
    """

    def __init__(self, root, *, log=None):
        self.root = Path(root)
        self.log = _log.info if log is None else log

    def __repr__(self):
        return f"Store({str(self.root)!r})"

    def path(self, key, suffix):
        """Where the product of ``key`` lives: ``<root>/<kind>/<label>-<digest>{suffix}``."""
        return self.root / key.kind / f"{key.label}-{key.digest[:DIGEST_LENGTH]}{suffix}"

    def partial(self, key, suffix):
        """The temporary name a product of ``key`` is written to before it is published."""
        final = self.path(key, suffix)
        return final.with_name(f"{final.stem}.partial{suffix}")

    def has(self, key, suffix):
        """Whether the product of ``key`` is published (complete) in the store."""
        return self.path(key, suffix).is_file()

    def record_path(self, key, suffix):
        """The JSON record of a product's key beside it (with its size and SHA-256)."""
        final = self.path(key, suffix)
        return final.with_name(f"{final.stem}{suffix}.json")

    @contextlib.contextmanager
    def lock(self, key, suffix):
        """Hold the product's exclusive lock: one process makes it at a time.

        A second process waits for the first to publish (saying so in the log), then
        finds the product published.  The lock is ``flock`` on a file beside the product,
        released by the kernel when its holder dies, so a killed maker never blocks
        another.
        """
        final = self.path(key, suffix)
        final.parent.mkdir(parents=True, exist_ok=True)
        if fcntl is None:  # pragma: no cover - not POSIX
            yield
            return
        with open(final.with_name(f"{final.stem}{suffix}.lock"), "a") as handle:
            try:
                fcntl.flock(handle, fcntl.LOCK_EX | fcntl.LOCK_NB)
            except BlockingIOError:
                self.log(f"{key.kind} {key.label}: another process is making it; waiting")
                fcntl.flock(handle, fcntl.LOCK_EX)
            try:
                yield
            finally:
                fcntl.flock(handle, fcntl.LOCK_UN)

    def publish(self, key, suffix, partial=None):
        """Rename a complete ``partial`` file to the product's path; write its key record.

        The record holds the key's ingredients, the product's size in bytes and its
        SHA-256, which :meth:`damage` checks on reuse.
        """
        final = self.path(key, suffix)
        partial = Path(partial) if partial is not None else self.partial(key, suffix)
        record = self.record_path(key, suffix)
        text = json.dumps(dict(key.record, label=key.label, digest=key.digest,
                               size=partial.stat().st_size, sha256=file_digest(partial)),
                          indent=1)
        scratch = record.with_name(f"{record.name}.{os.getpid()}.partial")
        scratch.write_text(text + "\n")
        os.replace(scratch, record)
        os.replace(partial, final)
        return final

    def damage(self, key, suffix, verify=None):
        """What is wrong with a published product (None if nothing is).

        Its size and SHA-256 against those its record holds; a product published before
        records held them is checked by ``verify(path)`` instead, if given (it returns
        a description of the damage, or None).
        """
        final = self.path(key, suffix)
        try:
            record = json.loads(self.record_path(key, suffix).read_text())
        except (OSError, ValueError):
            record = {}
        if not isinstance(record, dict) or "sha256" not in record:
            return verify(final) if verify is not None else None
        try:
            size = final.stat().st_size
        except FileNotFoundError:
            return "it is gone (set aside by another process)"
        if size != record.get("size"):
            return f"its size is {size} bytes, {record.get('size')} when it was published"
        if file_digest(final) != record["sha256"]:
            return "its bytes changed since it was published (SHA-256 differs)"
        return None

    def set_aside(self, key, suffix, why):
        """Move a damaged product and its record to ``<root>/damaged/`` and log why."""
        final = self.path(key, suffix)
        folder = self.root / "damaged"
        folder.mkdir(parents=True, exist_ok=True)
        stamp = time.strftime("%Y%m%dT%H%M%S")
        moved = folder / f"{final.name}.{stamp}-{os.getpid()}"
        os.replace(final, moved)
        record = self.record_path(key, suffix)
        if record.is_file():
            os.replace(record, folder / f"{record.name}.{stamp}-{os.getpid()}")
        self.log(f"{key.kind} {key.label}: {final.name} is damaged ({why}); set aside as "
                 f"{moved}, making it again")
        return moved

    def reuse(self, key, suffix, load, verify=None, *, repair=False):
        """The published product of ``key``, loaded; None if there is none.

        A product that fails :meth:`damage` or whose ``load`` raises ``OSError``,
        ``ValueError`` or ``KeyError`` gives None, so that the caller makes it again; with
        ``repair`` (only under the product's :meth:`lock`, so that no two processes move
        it at once) it is first set aside (:meth:`set_aside`).
        """
        final = self.path(key, suffix)
        if not final.is_file():
            return None
        why = self.damage(key, suffix, verify)
        if why is None:
            try:
                product = load(final)
            except (OSError, ValueError, KeyError) as exc:
                why = f"{type(exc).__name__}: {exc}"
            else:
                self.log(f"{key.kind} {key.label}: reused ({final})")
                return product
        if repair and final.is_file():
            self.set_aside(key, suffix, why)
        return None

    def fetch(self, key, make, *, suffix, load, save=None, verify=None):
        """The product of ``key``: loaded when published, else made, published and loaded.

        Parameters
        ----------
        key : Key
        make : callable
            With ``save``: ``make()`` returns the product, and ``save(product, path)``
            writes it.  Without: ``make(path)`` writes the product to ``path`` itself (a
            run file, which streams as it goes) and its return value is ignored.
        suffix : str
            File extension (``".h5"``, ``".json"``).
        load : callable
            ``load(path)``: the product from its file.
        save : callable, optional
            See ``make``.
        verify : callable, optional
            ``verify(path)``: a description of what is wrong with a product published
            without a recorded digest, or None (see :meth:`damage`).

        Returns
        -------
        (object, Path, bool)
            The product, its path, and whether it was reused.  A damaged product is set
            aside and made again; the making holds the product's :meth:`lock`.
        """
        final = self.path(key, suffix)
        product = self.reuse(key, suffix, load, verify)
        if product is not None:
            return product, final, True
        with self.lock(key, suffix):  # made while we waited, or damaged: set aside
            product = self.reuse(key, suffix, load, verify, repair=True)
            if product is not None:
                return product, final, True
            self.log(f"{key.kind} {key.label}: making ({final.name})")
            partial = final.with_name(f"{final.stem}.{os.getpid()}.partial{suffix}")
            partial.unlink(missing_ok=True)
            try:
                if save is None:
                    make(partial)
                else:
                    save(make(), partial)
                self.publish(key, suffix, partial)
            finally:
                partial.unlink(missing_ok=True)
        return load(final), final, False
