"""One store for every product: keyed by what made it, published atomically, reused on a match.

A product (a packing, a run file, a strain record, a summary) is made by code from
parameters and from other products.  Its :class:`Key` is a digest of

* its ``kind`` (``"packing"``, ``"run"``, ``"strain"``, ``"summary"``, ...),
* its full parameters (canonical JSON: floats written exactly, keys sorted),
* the keys of its inputs (the packing a run starts from, the run a strain continues),
* the source of the code that makes it: the module named, and every module of this
  package that it imports, transitively (:func:`code_digest`).

A product lives at ``<root>/<kind>/<label>-<digest>.<ext>`` beside a ``.json`` record of
its key's ingredients; it is written to a temporary name in the same folder and renamed
once complete (``os.replace`` is atomic on POSIX), so a product that exists is complete.
:meth:`Store.fetch` reuses a product only when its key matches and makes it otherwise,
and the log says which.  Two workers asking for one product at once both make it and the
second rename wins: the same bytes, no half file.

Reduced units throughout (σ, m, K, τ) in every parameter.
"""

from __future__ import annotations

import ast
import functools
import hashlib
import json
import math
import os
import sys
import time
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np

__all__ = ["Key", "Store", "code_digest", "canonical", "say"]

#: Length of the digest in file names (hex characters; 64 bits).
DIGEST_LENGTH = 16
_PACKAGE = "openmm_granular"
_ROOT = Path(__file__).resolve().parents[1]


def say(message):
    """A progress line on stderr with the wall-clock time (runs last for hours)."""
    print(f"[{time.strftime('%H:%M:%S')}] {message}", file=sys.stderr, flush=True)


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
    if f"{_PACKAGE}.engine.law.plugin" in sources:
        tree = _ROOT / "engine" / "cpp"
        for cpp in sorted(tree.rglob("*")):
            if cpp.is_file() and cpp.suffix in (".cpp", ".h", ".txt", ".i"):
                digest.update(cpp.relative_to(tree).as_posix().encode() + b"\0"
                              + cpp.read_bytes())
    return digest.hexdigest()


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
    """

    kind: str
    label: str
    params: dict = field(default_factory=dict)
    inputs: tuple = ()
    code: str = ""

    @functools.cached_property
    def record(self):
        """The JSON-ready ingredients of the key (kind, params, inputs, code)."""
        return dict(kind=self.kind, params=canonical(self.params), inputs=list(self.inputs),
                    code=self.code)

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
        out = [name for name in ("kind", "inputs", "code") if other.get(name) != mine[name]]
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
        Called with one line per product fetched ("reused ..." or "making ...");
        default: :func:`say`.
    """

    def __init__(self, root, *, log=say):
        self.root = Path(root)
        self.log = log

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

    def publish(self, key, suffix, partial=None):
        """Rename a complete ``partial`` file to the product's path; write its key record."""
        final = self.path(key, suffix)
        partial = Path(partial) if partial is not None else self.partial(key, suffix)
        record = final.with_name(f"{final.stem}{suffix}.json")
        text = json.dumps(dict(key.record, label=key.label, digest=key.digest), indent=1)
        scratch = record.with_name(f"{record.name}.{os.getpid()}.partial")
        scratch.write_text(text + "\n")
        os.replace(scratch, record)
        os.replace(partial, final)
        return final

    def fetch(self, key, make, *, suffix, load, save=None):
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

        Returns
        -------
        (object, Path, bool)
            The product, its path, and whether it was reused.
        """
        final = self.path(key, suffix)
        if final.is_file():
            self.log(f"{key.kind} {key.label}: reused ({final})")
            return load(final), final, True
        final.parent.mkdir(parents=True, exist_ok=True)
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
