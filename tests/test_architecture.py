"""The shape of the package: layers that import downwards only, no cycles, small rooms."""

import ast
import importlib
import io
import pkgutil
import re
import subprocess
import tokenize
import sys
from pathlib import Path

import pytest

import openmm_granular
from openmm_granular.workflow import store

PACKAGE = Path(openmm_granular.__file__).resolve().parent
#: The layers, bottom first: a module may import its own layer and the ones below.
LAYERS = ("engine", "analysis", "workflow", "paper", "cli")
#: The engine's subpackages, bottom first: each imports only itself and the ones before it.
ROOMS = ("law", "model", "reports", "runfile", "run")
#: Limits of a module and of a function (lines of code: no docstrings, blanks, comments).
MODULE_LINES, FUNCTION_LINES = 500, 80


def _modules():
    out = {}
    for path in PACKAGE.rglob("*.py"):
        parts = list(path.relative_to(PACKAGE.parent).with_suffix("").parts)
        if parts[-1] == "__init__":
            parts = parts[:-1]
        out[".".join(parts)] = path
    return out


def _graph():
    modules = _modules()
    return {name: {d for d in store._imports(path, name) if d in modules and d != name}
            for name, path in modules.items()}


def _layer(module):
    parts = module.split(".")
    return parts[1] if len(parts) > 1 and parts[1] in LAYERS else None


def test_no_module_imports_in_a_cycle():
    graph, done = _graph(), set()

    def visit(node, path):
        if node in path:
            pytest.fail(f"import cycle: {' -> '.join(path[path.index(node):] + [node])}")
        if node in done:
            return
        for dep in sorted(graph[node]):
            visit(dep, path + [node])
        done.add(node)

    for node in sorted(graph):
        visit(node, [])
    assert len(done) == len(graph) > 40


def test_every_layer_imports_only_its_own_and_the_ones_below():
    upward = []
    for module, deps in _graph().items():
        mine = _layer(module)
        for dep in deps:
            theirs = _layer(dep)
            if mine and theirs and LAYERS.index(theirs) > LAYERS.index(mine):
                upward.append(f"{module} -> {dep}")
    assert upward == []


def _room(module):
    parts = module.split(".")
    return parts[2] if len(parts) > 2 and parts[1] == "engine" and parts[2] in ROOMS else None


def test_the_engines_rooms_import_only_their_own_and_the_ones_before():
    """law → model → reports → runfile → run; every module of the engine is in a room."""
    upward, homeless = [], []
    for module, deps in _graph().items():
        if module.startswith("openmm_granular.engine.") and not _room(module):
            homeless.append(module)
        mine = _room(module)
        for dep in deps:
            theirs = _room(dep)
            if mine and theirs and ROOMS.index(theirs) > ROOMS.index(mine):
                upward.append(f"{module} -> {dep}")
    assert upward == []
    assert homeless == []
    for room in ROOMS:  # each room's docstring names the modules it holds
        package = importlib.import_module(f"openmm_granular.engine.{room}")
        for info in pkgutil.iter_modules(package.__path__):
            assert f"``{info.name}``" in package.__doc__, (room, info.name)


@pytest.mark.parametrize("modules", [
    ["analysis.attenuation", "analysis.fits", "analysis.fluid", "analysis.fronts",
     "analysis.spectra", "analysis.modes", "analysis.theory", "analysis.shear", "analysis.ensemble",
     "analysis.render"],
    ["engine.law.forces", "engine.model.packing", "engine.model.lattices", "engine.model.contacts",
     "engine.model.impulse", "engine.reports.observables", "engine.runfile.reader",
     "engine.runfile.writer", "engine.runfile.integrity"],
    ["paper.report", "paper.claims", "paper.registry"],
])
def test_analysis_run_files_and_the_report_need_no_openmm(modules):
    """Reading and analysing what a run wrote, and rebuilding the report, load no OpenMM."""
    code = ("import sys\n" + "".join(f"import openmm_granular.{m}\n" for m in modules)
            + "print(sorted(m for m in sys.modules if m.split('.')[0] == 'openmm'))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         check=True).stdout.strip()
    assert out == "[]"


def _docstring_lines(tree):
    """The line numbers the docstrings of a module's module, classes and functions take."""
    lines = set()
    for node in ast.walk(tree):
        if isinstance(node, (ast.Module, ast.ClassDef, ast.FunctionDef, ast.AsyncFunctionDef)):
            first = node.body[0] if node.body else None
            if (isinstance(first, ast.Expr) and isinstance(first.value, ast.Constant)
                    and isinstance(first.value.value, str)):
                lines.update(range(first.lineno, first.end_lineno + 1))
    return lines


def _code_lines(text, tree, start=1, stop=None):
    """Lines of code from ``start`` to ``stop``: no docstrings, blank lines or comments."""
    lines = text.splitlines()[start - 1:stop]
    skip = _docstring_lines(tree)
    return sum(1 for number, line in enumerate(lines, start)
               if line.strip() and not line.strip().startswith("#") and number not in skip)


def test_code_lines_count_code_only():
    text = 'x = 1\n\n# a comment\ndef f():\n    """Doc\n\n    more.\n    """\n    return 2\n'
    tree = ast.parse(text)
    assert _code_lines(text, tree) == 3
    assert _code_lines(text, tree, 4, 9) == 2


def test_modules_and_functions_stay_small_unless_a_reason_is_written():
    """≤ 500 lines of code a module, ≤ 80 a function (docstrings, blanks and comments do not
    count), or ``# long: <reason>`` on the function's first lines."""
    too_long = []
    for name, path in _modules().items():
        text = path.read_text()
        tree = ast.parse(text)
        if _code_lines(text, tree) > MODULE_LINES:
            too_long.append(f"module {name}: {_code_lines(text, tree)} lines of code")
        for node in ast.walk(tree):
            if isinstance(node, (ast.FunctionDef, ast.AsyncFunctionDef)):
                head = "\n".join(text.splitlines()[node.lineno - 1:node.lineno + 2])
                lines = _code_lines(text, tree, node.body[0].lineno, node.end_lineno)
                if lines > FUNCTION_LINES and "# long:" not in head:
                    too_long.append(f"{name}.{node.name}: {lines} lines")
    assert too_long == []


def _continued_lines(text):
    """Lines of ``text`` that end in a backslash outside a string (a line continuation)."""
    in_string = set()
    for token in tokenize.generate_tokens(io.StringIO(text).readline):
        if token.type == tokenize.STRING:
            in_string.update(range(token.start[0], token.end[0]))
    return [number for number, line in enumerate(text.splitlines(), 1)
            if line.rstrip().endswith("\\") and number not in in_string]


def test_no_line_is_continued_with_a_backslash():
    """Brackets continue a line; a backslash hides the statement from source tools."""
    assert _continued_lines('x = 1 + \\\n    2\ny = """a \\\nb"""\n') == [1]
    found = [f"{name}:{number}" for name, path in _modules().items()
             for number in _continued_lines(path.read_text())]
    assert found == []


def test_the_top_level_names_are_the_engines_and_all_resolve():
    from openmm_granular import engine

    assert openmm_granular.__all__ == engine.__all__
    for name in openmm_granular.__all__:
        assert getattr(openmm_granular, name) is getattr(engine, name)
    for sub in ("engine", "analysis", "workflow", "paper"):
        assert getattr(openmm_granular, sub).__doc__.strip()  # each names its rooms
    with pytest.raises(AttributeError, match="no attribute 'nothing'"):
        openmm_granular.nothing


def _public_objects():
    """(qualified name, object) of every public function and class of engine and analysis."""
    import inspect

    for layer in ("engine", "analysis"):
        package = importlib.import_module(f"openmm_granular.{layer}")
        for info in pkgutil.walk_packages(package.__path__, f"{package.__name__}."):
            module = importlib.import_module(info.name)
            for name in getattr(module, "__all__", []):
                obj = getattr(module, name)
                if not (inspect.isfunction(obj) or inspect.isclass(obj)):
                    continue  # constants
                if obj.__module__ != module.__name__:
                    continue  # documented where it is defined
                yield f"{module.__name__}.{name}", obj


def test_every_public_function_and_class_of_engine_and_analysis_has_an_example():
    """Each has an ``Examples`` section (run as a doctest by ``--doctest-modules``)."""
    import inspect

    missing = []
    for name, obj in _public_objects():
        doc = inspect.getdoc(obj) or ""
        if "Examples\n--------" not in doc or ">>>" not in doc:
            missing.append(name)
    assert missing == []


#: A numeric entry (its numpydoc type names a number or an array of numbers).
NUMERIC = re.compile(r"\b(float|int|ndarray|array_like|complex)\b")
#: The reduced units (σ = m = K = 1 and the time τ they make), as a unit: "in m", "K/σ",
#: "(m)", not the letter m of a shape or a name.
REDUCED = re.compile(r"σ|τ|\bK\b(?![,_])|\b([Ii]n|of) m\b|1/m\b|\(m\)|\bm σ|\bmass(es)?\b")
#: What a count counts (in the plural, or "count"/"number of"), or a wall-clock or
#: storage unit.
COUNTED = re.compile(r"(?i)\b(steps|reports|grains|layers|rows|bins|particles|points|"
                     r"blocks|segments|contacts|frames|realisations|seeds|threads|"
                     r"count|number of|index|indices|seed|bytes|seconds|in s)\b")
#: A pure number, one in the units of another input, or an SI input at the package's edge
#: (a material's properties, converted once, engine.law.units).
OTHERWISE = re.compile(r"(?i)dimensionless|units of|\bSI\b")


def test_every_numeric_entry_of_a_public_docstring_names_its_units():
    """Each number or array among Parameters, Returns, Attributes and Yields says what it is
    measured in: reduced units (σ, τ, K, m), a count (steps, reports, grains, ...), seconds or
    bytes, "dimensionless", or "units of" another input; a docstring that takes a physical
    quantity says the units are reduced."""
    import inspect

    from numpydoc.docscrape import ClassDoc, FunctionDoc

    unnamed, unreduced = [], []
    for name, obj in _public_objects():
        doc = (ClassDoc(obj, config={"show_class_members": False}) if inspect.isclass(obj)
               else FunctionDoc(obj))
        physical = False
        for section in ("Parameters", "Returns", "Yields", "Attributes", "Other Parameters"):
            for entry in doc[section]:
                if not NUMERIC.search(entry.type) or "of bool" in entry.type:
                    continue
                text = f"{entry.type} {' '.join(entry.desc)}"
                physical = physical or bool(REDUCED.search(text))
                if not (REDUCED.search(text) or COUNTED.search(text) or OTHERWISE.search(text)):
                    unnamed.append(f"{name} {section}: {entry.name or '(unnamed)'}")
        if physical and "reduced units" not in inspect.getdoc(obj):
            unreduced.append(name)
    assert unnamed == []
    assert unreduced == []
