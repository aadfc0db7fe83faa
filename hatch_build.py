"""Hatchling build hook: compile the native Hertz plugin into the wheel.

CMake (PyPI's ``cmake``, a build requirement) builds ``openmm_granular/engine/cpp`` against
the headers and ``libOpenMM`` of the ``openmm`` wheel in the build environment (another
build requirement).  The libraries (``libGranularHertz.so`` and whichever device libraries
``libGranularHertz{OpenCL,CUDA,HIP}.so`` CMake could build) and ``build-info.json`` (the
OpenMM version, the flags, each library's sha256, the sources' hash) go into the wheel at
``openmm_granular/engine/cpp/lib/``; an editable install builds them into that folder of
the source tree.  The wheel is then platform-tagged and pins the OpenMM it was built
against (``openmm==X``).

Without a C++ compiler, CMake or OpenMM's headers, or when the build fails, the hook says
so in one line and the wheel is pure Python (the package then builds the plugin into its
cache on first use, or uses the CustomNonbondedForce).

Environment:

``GRANULAR_NATIVE=1``
    Compile for this machine's CPU (``-DGRANULAR_NATIVE=ON``: ``-march=native``); the
    default is the compiler's portable baseline (x86-64 on amd64).
``GRANULAR_BUILD_PLUGIN=0``
    Do not compile: a pure-Python wheel.
``GRANULAR_BUILD_VERBOSE=1``
    Show CMake's and the compiler's output (pip shows it with ``-v``).
"""

from __future__ import annotations

import hashlib
import json
import os
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

from hatchling.builders.hooks.plugin.interface import BuildHookInterface

PACKAGE_LIB = "openmm_granular/engine/cpp/lib"
_SUFFIX = ".so" if sys.platform != "darwin" else ".dylib"
LIBRARIES = ["libGranularHertz" + _SUFFIX] + [f"libGranularHertz{name}{_SUFFIX}"
                                              for name in ("OpenCL", "CUDA", "HIP")]


class PluginBuildFailed(RuntimeError):
    """The plugin could not be compiled here (the reason in one line)."""


def sources_digest(source):
    """sha256 of the plugin's sources (as ``openmm_granular.engine.plugin`` computes it)."""
    digest = hashlib.sha256()
    source = Path(source)
    for path in sorted(source.rglob("*")):
        relative = path.relative_to(source)
        if path.is_file() and relative.parts[0] != "lib" and path.suffix in (".cpp", ".h", ".txt", ".i"):
            digest.update(relative.as_posix().encode() + b"\0")
            digest.update(path.read_bytes())
    return digest.hexdigest()


def _sha256(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def _truthy(name):
    return os.environ.get(name, "").strip().lower() in ("1", "on", "true", "yes")


def _cmake():
    try:
        import cmake  # PyPI's cmake: a build requirement

        found = Path(cmake.CMAKE_BIN_DIR) / "cmake"
        if found.exists():
            return str(found)
    except (ImportError, AttributeError):
        pass
    found = shutil.which("cmake")
    if found is None:
        raise PluginBuildFailed("no cmake (pip install cmake)")
    return found


def _compiler():
    """The C++ compiler CMake will use, or PluginBuildFailed (a clear reason)."""
    cxx = os.environ.get("CXX")
    if cxx:
        first = cxx.split()[0]
        found = shutil.which(first)
        if found is None:
            raise PluginBuildFailed(f"no C++ compiler (CXX={cxx} is not an executable)")
        return found
    for name in ("c++", "g++", "clang++"):
        found = shutil.which(name)
        if found:
            return found
    raise PluginBuildFailed("no C++ compiler on PATH (c++, g++, clang++; or set CXX)")


def _openmm():
    try:
        import openmm.version
    except ImportError as error:
        raise PluginBuildFailed(f"openmm is not importable in the build environment ({error})")
    prefix = Path(openmm.version.openmm_library_path).parent
    if not (prefix / "include" / "openmm" / "internal" / "CustomCPPForceImpl.h").exists():
        raise PluginBuildFailed(f"OpenMM's C++ headers are not under {prefix / 'include'}")
    from importlib.metadata import version

    return prefix, openmm.version.full_version, version("openmm")


def build_plugin(source, out, *, native=False, verbose=False, jobs=None):
    """Compile the plugin from ``source`` into the (emptied) folder ``out``.

    Returns the build-info dict (also written to ``out/build-info.json``); raises
    PluginBuildFailed with a one-line reason.
    """
    source, out = Path(source), Path(out)
    cmake = _cmake()
    compiler = _compiler()
    prefix, full_version, dist_version = _openmm()
    if out.exists():
        shutil.rmtree(out)
    out.mkdir(parents=True)
    with tempfile.TemporaryDirectory(prefix="granular-build-") as work:
        commands = [
            [cmake, "-S", str(source), "-B", work, f"-DOPENMM_DIR={prefix}",
             "-DCMAKE_BUILD_TYPE=Release", f"-DGRANULAR_NATIVE={'ON' if native else 'OFF'}",
             f"-DCMAKE_CXX_COMPILER={compiler}"],
            [cmake, "--build", work, "--parallel", str(jobs or os.cpu_count() or 2)],
        ]
        for command in commands:
            done = subprocess.run(command, capture_output=not verbose, text=True)
            if done.returncode != 0:
                log = (done.stdout or "") + (done.stderr or "")
                last = [line.strip() for line in log.splitlines() if line.strip()]
                why = last[-1] if last else f"exit status {done.returncode}"
                raise PluginBuildFailed(f"`{' '.join(command[:2])} ...` failed: {why}")
        libraries = {}
        for name in LIBRARIES:
            built = Path(work) / name
            if built.exists():
                shutil.copy2(built, out / name)
                libraries[name] = _sha256(out / name)
        if LIBRARIES[0] not in libraries:
            raise PluginBuildFailed(f"CMake built no {LIBRARIES[0]}")
        cache = (Path(work) / "CMakeCache.txt").read_text(errors="replace")
        compiler_id = next((line.split("=", 1)[1] for line in cache.splitlines()
                            if line.startswith("CMAKE_CXX_COMPILER:")), compiler)
    info = {
        "openmm": full_version,
        "openmm_dist": dist_version,
        "flags": "native" if native else "portable",
        "march": "-march=native" if native else "compiler default (baseline)",
        "compiler": compiler_id,
        "libraries": libraries,
        "sources": sources_digest(source),
    }
    (out / "build-info.json").write_text(json.dumps(info, indent=2) + "\n")
    return info


class CustomBuildHook(BuildHookInterface):
    """Compile the plugin for wheels (standard and editable); sdists carry sources only."""

    PLUGIN_NAME = "custom"

    def initialize(self, version, build_data):
        self._temp = None
        if self.target_name != "wheel":
            return
        source = Path(self.root) / "openmm_granular" / "engine" / "cpp"
        editable = version == "editable"
        if editable:  # the package is imported from the source tree
            out = source / "lib"
        else:
            self._temp = tempfile.mkdtemp(prefix="granular-wheel-")
            out = Path(self._temp) / "lib"
        if os.environ.get("GRANULAR_BUILD_PLUGIN", "1").strip().lower() in ("0", "off", "no"):
            self._say("not building the Hertz plugin (GRANULAR_BUILD_PLUGIN=0): a "
                      "pure-Python wheel")
            self._clear(out, editable)
            return
        native = _truthy("GRANULAR_NATIVE")
        try:
            info = build_plugin(source, out, native=native,
                                verbose=_truthy("GRANULAR_BUILD_VERBOSE"))
        except (PluginBuildFailed, OSError) as error:
            self._say(f"the Hertz plugin was not built ({error}): a pure-Python wheel; the "
                      f"package will build it on first use or use the CustomNonbondedForce")
            self._clear(out, editable)
            return
        if not editable:
            for path in sorted(out.iterdir()):
                build_data["force_include"][str(path)] = f"{PACKAGE_LIB}/{path.name}"
        build_data["pure_python"] = False
        build_data["infer_tag"] = True
        build_data["dependencies"].append(f"openmm=={info['openmm_dist']}")
        self._say(f"built the Hertz plugin ({info['flags']}, OpenMM {info['openmm']}: "
                  f"{', '.join(info['libraries'])})")

    def finalize(self, version, build_data, artifact_path):
        if getattr(self, "_temp", None):
            shutil.rmtree(self._temp, ignore_errors=True)

    @staticmethod
    def _clear(out, editable):
        """No stale library beside the sources (an earlier editable build's)."""
        if editable and out.exists():
            shutil.rmtree(out)

    def _say(self, line):
        print(f"openmm-granular: {line}", file=sys.stderr, flush=True)
