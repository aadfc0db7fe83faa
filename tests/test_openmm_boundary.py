"""The package reaches OpenMM through its public API only.

No private OpenMM function (``XmlSerializer._deserializeForce`` and the like, any
``openmm.…._name``), no SWIG ``this`` address, no ``ctypes``: the plugin's objects are made
and read through its SWIG wrapper (``engine/cpp/python``) or OpenMM's public
``XmlSerializer``.  In the C++, the platform's arrays are reached through one accessor.
"""

import ast
from pathlib import Path

import openmm_granular

PACKAGE = Path(openmm_granular.__file__).resolve().parent
CPP = PACKAGE / "engine" / "cpp"


def _openmm_names(tree):
    """The names a module binds to openmm or to something inside it."""
    names = set()
    for node in ast.walk(tree):
        if isinstance(node, ast.Import):
            for alias in node.names:
                if alias.name.split(".")[0] in ("openmm", "simtk"):
                    names.add((alias.asname or alias.name).split(".")[0])
        elif isinstance(node, ast.ImportFrom) and node.module and node.level == 0:
            if node.module.split(".")[0] in ("openmm", "simtk"):
                names.update(alias.asname or alias.name for alias in node.names)
    return names


def _root(node):
    """The name an attribute chain starts from, and the chain's attributes."""
    chain = []
    while isinstance(node, ast.Attribute):
        chain.append(node.attr)
        node = node.value
    return (node.id if isinstance(node, ast.Name) else None), chain[::-1]


def violations(source, name="<module>"):
    """Where a module's source reaches past OpenMM's public API, in words.

    >>> violations("import openmm\\nopenmm.XmlSerializer._deserializeForce(x)")
    ['<module>:2: private openmm.XmlSerializer._deserializeForce']
    >>> violations("f(integrator.this)"), violations("import ctypes")
    (['<module>:1: SWIG address .this'], ['<module>:1: ctypes'])
    >>> violations("from openmm import XmlSerializer as X\\nX._cloneForce(f)")
    ['<module>:2: private X._cloneForce']
    >>> violations("import openmm\\nopenmm.XmlSerializer.deserialize(x); self._private")
    []
    """
    tree = ast.parse(source)
    openmm_names = _openmm_names(tree)
    found = []
    for node in ast.walk(tree):
        where = f"{name}:{getattr(node, 'lineno', '?')}"
        if isinstance(node, ast.Import):
            modules = [alias.name for alias in node.names]
        elif isinstance(node, ast.ImportFrom):
            modules = [node.module or ""]
        else:
            modules = []
        if any(module.split(".")[0] == "ctypes" for module in modules):
            found.append(f"{where}: ctypes")
        if not isinstance(node, ast.Attribute):
            continue
        root, chain = _root(node)
        dotted = ".".join([root or "?"] + chain)
        private = node.attr.startswith("_") and not node.attr.startswith("__")
        if node.attr == "this":
            found.append(f"{where}: SWIG address .this")
        elif node.attr.startswith(("_serialize", "_deserialize", "_clone")):
            found.append(f"{where}: private {dotted}")
        elif private and root in openmm_names:
            found.append(f"{where}: private {dotted}")
    return found


def test_no_module_reaches_past_openmms_public_api():
    found = []
    for path in sorted(PACKAGE.rglob("*.py")):
        found += violations(path.read_text(), str(path.relative_to(PACKAGE.parent)))
    assert found == []


def test_the_platforms_arrays_are_reached_through_one_cast():
    """``ReferencePlatform::PlatformData`` is cast once (one accessor), and nothing in the
    plugin's C++ is ``reinterpret_cast``."""
    sources = {path: path.read_text() for path in CPP.rglob("*") if path.suffix in (".cpp", ".h")}
    casts = sum(text.count("_cast<ReferencePlatform::PlatformData*>") for text in sources.values())
    assert casts == 1
    assert [str(path) for path, text in sources.items() if "reinterpret_cast" in text] == []
