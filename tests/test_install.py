"""The package as a user gets it: a wheel in a fresh virtual environment, run from nowhere.

``pip wheel .`` compiles the native Hertz plugin into the wheel (``hatch_build.py``); the
tests install that wheel into a new venv and run it on a PATH with neither cmake nor a C++
compiler, so any build at run time would fail and show.  The native wheel's test reuses
this environment's packages (a ``.pth`` file) instead of installing them again; the
reproduction test installs every dependency, as a user's ``pip install`` does.
"""

import json
import os
import shutil
import subprocess
import sys
import sysconfig
import textwrap
import zipfile
from pathlib import Path

import openmm.version
import pytest

ROOT = Path(__file__).resolve().parents[1]
REQUIRE_PLUGIN = os.environ.get("GRANULAR_REQUIRE_PLUGIN") == "1"


def _uv():
    """The ``uv`` installer (a test dependency: it fills a fresh venv in seconds)."""
    found = shutil.which("uv", path=str(Path(sys.executable).parent)) or shutil.which("uv")
    if found is None:
        pytest.skip("uv is not installed (pip install 'openmm-granular[test]')")
    return found


def _clean_env(**extra):
    env = {k: v for k, v in os.environ.items()
           if k not in ("PYTHONPATH", "VIRTUAL_ENV") and not k.startswith("GRANULAR_")}
    env["UV_PYTHON_DOWNLOADS"] = "never"  # this interpreter, never a downloaded one
    env.update(extra)
    return env


def _wheel(out, env=None, verbose=False):
    """``pip wheel . --no-deps`` into ``out``: the wheel's path and pip's output (with the
    build hook's, where ``verbose``)."""
    done = subprocess.run([sys.executable, "-m", "pip", "wheel", "--no-deps", "-w", str(out),
                           str(ROOT)] + (["-v"] if verbose else []), capture_output=True,
                          text=True, timeout=900, env=env)
    assert done.returncode == 0, done.stdout[-2000:] + done.stderr[-3000:]
    wheel, = Path(out).glob("openmm_granular-*.whl")
    return wheel, done.stdout + done.stderr


@pytest.fixture(scope="module")
def wheel(tmp_path_factory):
    """The wheel ``pip wheel .`` builds here (with the plugin where a compiler is)."""
    path, log = _wheel(tmp_path_factory.mktemp("dist"))
    with zipfile.ZipFile(path) as archive:
        names = archive.namelist()
    native = "openmm_granular/engine/cpp/lib/build-info.json" in names
    if not native and REQUIRE_PLUGIN:
        pytest.fail(f"the wheel was built without the plugin:\n{log[-3000:]}")
    return path, native


def _venv(uv, where, *, reuse=True):
    """A fresh venv at ``where``; with ``reuse`` it sees this environment's packages."""
    env = _clean_env()
    subprocess.run([uv, "venv", "-q", "--python", sys.executable, str(where)], check=True,
                   env=env, timeout=120)
    python = where / "bin" / "python"
    if reuse:  # this env's site-packages after the venv's own (the wheel's package first)
        site = subprocess.run([str(python), "-c", "import sysconfig; "
                               "print(sysconfig.get_paths()['purelib'])"], check=True,
                              capture_output=True, text=True).stdout.strip()
        (Path(site) / "granular-test-deps.pth").write_text(sysconfig.get_paths()["purelib"]
                                                           + "\n")
    return python


def _install(uv, python, wheel, *, deps=False):
    command = [uv, "pip", "install", "-q", "--python", str(python), str(wheel)]
    subprocess.run(command + ([] if deps else ["--no-deps"]), check=True, env=_clean_env(),
                   timeout=900)


#: A short impulse in the installed package (contact force CONTACT), then which library it
#: loaded, whether a plugin build was attempted, and the warnings it gave.
IMPULSE = textwrap.dedent("""
    import json, warnings
    warnings.simplefilter("always")
    import openmm_granular as g
    from openmm_granular.engine.law import nativebuild, plugin
    built, compile_plugin = [], nativebuild.compile_plugin
    def counted(*args, **kwargs):
        built.append(str(args[0]))
        return compile_plugin(*args, **kwargs)
    nativebuild.compile_plugin = counted
    with warnings.catch_warnings(record=True) as caught:
        warnings.simplefilter("always")
        run = g.run_impulse(g.hexagonal(12, 4), 0.01, steps=200, platform="Reference",
                            contact_force=CONTACT)
    face = plugin._state["face"]
    print(json.dumps({"loaded": str(plugin._state["loaded"]), "package": g.__file__,
                      "face": None if face is None else face.name,
                      "built": built, "warnings": [str(w.message) for w in caught],
                      "energy": float(run.streams["thermo"]["total"][-1])}))
""")


def _impulse(python, contact, env, cwd):
    done = subprocess.run([str(python), "-c", IMPULSE.replace("CONTACT", repr(contact))],
                          cwd=cwd, env=env, capture_output=True, text=True, timeout=300)
    assert done.returncode == 0, done.stderr[-3000:]
    return json.loads(done.stdout.strip().splitlines()[-1])


def _bare_path(venv):
    """A PATH with the venv's bin and the system's basic tools, but no cmake nor compiler."""
    bare = venv.parent / "bare-bin"
    bare.mkdir(exist_ok=True)
    for tool in ("sh", "uname", "ldconfig"):  # what Python's platform and ctypes may ask
        found = shutil.which(tool)
        if found and not (bare / tool).exists():
            (bare / tool).symlink_to(found)
    path = f"{venv / 'bin'}{os.pathsep}{bare}"
    for tool in ("cmake", "c++", "g++", "clang++", "cc", "gcc"):
        assert shutil.which(tool, path=path) is None, f"{tool} on the bare PATH"
    return path


def test_the_wheel_carries_the_plugin_for_this_openmm_and_runs_it_without_building(
        wheel, tmp_path):
    """The wheel pins the OpenMM it was built against; installed in a fresh venv and run
    on a PATH without cmake or a compiler, an impulse runs on its plugin: the library
    loaded is the installed one, made through the wheel's SWIG wrapper, no build is
    attempted, the cache stays empty."""
    path, native = wheel
    if not native:
        pytest.skip("no C++ compiler here: the wheel is pure Python (the next test)")
    with zipfile.ZipFile(path) as archive:
        metadata = archive.read(next(n for n in archive.namelist()
                                     if n.endswith(".dist-info/METADATA"))).decode()
        info = json.loads(archive.read("openmm_granular/engine/cpp/lib/build-info.json"))
    from importlib.metadata import version

    assert f"Requires-Dist: openmm=={version('openmm')}" in metadata.splitlines()
    assert info["openmm"] == openmm.version.full_version and info["flags"] == "portable"
    assert {"granularplugin.py", "_granularplugin.so"} <= set(info["libraries"])  # the wrapper
    assert "-none-any" not in path.name  # a platform wheel
    uv = _uv()
    venv = tmp_path / "fresh"
    python = _venv(uv, venv)
    _install(uv, python, path)
    cache = tmp_path / "xdg"
    env = _clean_env(PATH=_bare_path(venv), XDG_CACHE_HOME=str(cache), HOME=str(tmp_path))
    result = _impulse(python, "plugin", env, tmp_path)
    package = Path(result["package"]).parent
    assert package.is_relative_to(venv)  # the installed copy, not this checkout
    library = package / "engine" / "cpp" / "lib" / "libGranularHertz.so"
    assert Path(result["loaded"]) == library
    assert result["built"] == [] and result["energy"] > 0
    assert result["face"] == "swig"  # the wheel's wrapper: no private OpenMM call, no XML
    assert not [w for w in result["warnings"] if "plugin" in w or "Hertz" in w]
    assert not cache.exists() or not any(cache.rglob("*"))  # nothing written to a cache

    # a damaged installed library is never loaded: the package says so and, unable to
    # build here, uses the CustomNonbondedForce (one warning each)
    library.write_bytes(library.read_bytes()[:1024])
    result = _impulse(python, "auto", env, tmp_path)
    assert result["loaded"] == "None" and len(result["built"]) == 1
    damaged, fallback = [w for w in result["warnings"] if "plugin" in w or "Hertz" in w]
    assert "is not used" in damaged and "is damaged" in damaged
    assert "using the CustomNonbondedForce" in fallback and "not be built" in fallback


def test_without_a_compiler_the_wheel_is_pure_python_and_uses_the_custom_force(tmp_path):
    """``pip wheel .`` on a PATH with no C++ compiler still succeeds: a pure-Python wheel
    (no library, no OpenMM pin) that says so once and runs on the CustomNonbondedForce."""
    env = _clean_env(PATH=_bare_path(tmp_path / "none"))
    path, log = _wheel(tmp_path / "dist", env=env, verbose=True)
    assert path.name.endswith("-py3-none-any.whl"), path.name
    assert "the Hertz plugin was not built" in log
    with zipfile.ZipFile(path) as archive:
        names = archive.namelist()
        metadata = archive.read(next(n for n in names if n.endswith("METADATA"))).decode()
    assert not [n for n in names if "/cpp/lib/" in n]
    assert "openmm==" not in metadata
    assert "openmm_granular/engine/cpp/openmmapi/src/HertzForce.cpp" in names  # the sources
    uv = _uv()
    venv = tmp_path / "fresh"
    python = _venv(uv, venv)
    _install(uv, python, path)
    run_env = _clean_env(PATH=_bare_path(venv), XDG_CACHE_HOME=str(tmp_path / "xdg"),
                         HOME=str(tmp_path))
    result = _impulse(python, "auto", run_env, tmp_path)
    fallback, = [w for w in result["warnings"] if "plugin" in w or "Hertz" in w]
    assert "using the CustomNonbondedForce" in fallback
    assert "no C++ compiler" in fallback or "no cmake" in fallback
    assert result["loaded"] == "None" and result["energy"] > 0


def test_the_cache_folder_follows_xdg_and_granular_plugin_cache(monkeypatch, tmp_path):
    """``$GRANULAR_PLUGIN_CACHE`` first, then ``$XDG_CACHE_HOME/openmm-granular``, then
    ``~/.cache/openmm-granular``."""
    from openmm_granular.engine.law import nativebuild

    monkeypatch.delenv("GRANULAR_PLUGIN_CACHE", raising=False)
    monkeypatch.setenv("HOME", str(tmp_path / "home"))
    monkeypatch.delenv("XDG_CACHE_HOME", raising=False)
    assert nativebuild.cache_root() == tmp_path / "home" / ".cache" / "openmm-granular"
    monkeypatch.setenv("XDG_CACHE_HOME", str(tmp_path / "xdg"))
    assert nativebuild.cache_root() == tmp_path / "xdg" / "openmm-granular"
    assert nativebuild.cache_folder().parent == tmp_path / "xdg" / "openmm-granular"
    monkeypatch.setenv("GRANULAR_PLUGIN_CACHE", str(tmp_path / "mine"))
    assert nativebuild.cache_root() == tmp_path / "mine"


def test_a_wheel_in_a_fresh_venv_reproduces_chain_1d_from_an_empty_folder(wheel, tmp_path):
    """Install the wheel and its dependencies into a new venv, and run
    ``openmm-granular reproduce --quick --only chain_1d`` in an empty folder (~1 min)."""
    uv = _uv()
    env = _clean_env()
    venv = tmp_path / "fresh"
    python = _venv(uv, venv, reuse=False)
    _install(uv, python, wheel[0], deps=True)
    empty = tmp_path / "empty"
    empty.mkdir()
    where = subprocess.run([str(python), "-c", "import openmm_granular; "
                            "print(openmm_granular.__file__)"], cwd=empty, env=env,
                           check=True, capture_output=True, text=True).stdout.strip()
    assert Path(where).is_relative_to(venv)  # the installed copy, not this checkout
    result = subprocess.run([str(venv / "bin" / "openmm-granular"), "reproduce", "--quick",
                             "--only", "chain_1d", "--out", "repro"], cwd=empty, env=env,
                            capture_output=True, text=True, timeout=900)
    assert result.returncode == 0, result.stderr[-3000:]
    summary = json.loads((empty / "repro" / "chain_1d" / "chain_1d-quick.json").read_text())
    assert summary["protocol"] == "chain_1d" and len(summary["key"]) == 64
    # the parameter file came from the installed package's data
    assert (empty / "repro" / "chain_1d" / "chain_1d.toml").read_text() == (
        ROOT / "openmm_granular" / "paper" / "config" / "chain_1d.toml").read_text()
    assert "Appendix (1D)" in (empty / "repro" / "report.md").read_text()
    # a protocol on its own, from the installed package: its --help names the packaged file
    help_text = subprocess.run([str(venv / "bin" / "openmm-granular"), "run", "fig2a",
                                "--help"], cwd=empty, env=env, check=True,
                               capture_output=True, text=True).stdout
    assert "--quick" in help_text and "fig2a" in help_text
