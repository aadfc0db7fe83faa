"""Hatchling build hook: compile the native Hertz plugin into the wheel.

The build itself is ``openmm_granular/engine/law/nativebuild.py`` (loaded here on its own: the
build environment has OpenMM, a build requirement, but not the package's other
dependencies): CMake (PyPI's ``cmake``, another build requirement) compiles
``openmm_granular/engine/cpp`` against the headers and ``libOpenMM`` of the ``openmm``
wheel in the build environment, for the compiler's portable baseline (x86-64 on amd64).
The libraries, the plugin's SWIG wrapper (``granularplugin.py`` and its extension, for the
building Python, where SWIG and Python's headers were found) and ``build-info.json`` go into
the wheel at ``openmm_granular/engine/cpp/lib/``; the wheel is then platform-tagged and
pins the OpenMM it was built against (``openmm==X``), whose version the package checks
before it loads the library.

Without a C++ compiler, CMake or OpenMM's headers, or when the build fails, the hook says
so in one line and the wheel is pure Python: the package then builds the plugin into its
cache on first use where it can, or uses the CustomNonbondedForce.

An editable install (``pip install -e .``) compiles nothing: the sources there change
under it, so the package builds the plugin into its cache on first use (keyed by the
sources), or ahead of time with ``openmm-granular build-plugin``.

Environment:

``GRANULAR_NATIVE=1``
    Compile for this machine's CPU (``-march=native``): the wheel then runs only on CPUs
    like it.
``GRANULAR_BUILD_PLUGIN=0``
    Do not compile: a pure-Python wheel.
``GRANULAR_BUILD_VERBOSE=1``
    Show CMake's and the compiler's output (pip shows it with ``-v``).
"""

from __future__ import annotations

import importlib.util
import os
import shutil
import sys
import tempfile
from pathlib import Path

from hatchling.builders.hooks.plugin.interface import BuildHookInterface

#: The build, one definition (the package uses the same module at run time).
BUILD_MODULE = (Path(__file__).resolve().parent / "openmm_granular" / "engine" / "law"
                / "nativebuild.py")
#: Where the wheel carries the libraries.
PACKAGE_LIB = "openmm_granular/engine/cpp/lib"


def _nativebuild():
    spec = importlib.util.spec_from_file_location("_granular_nativebuild", BUILD_MODULE)
    module = importlib.util.module_from_spec(spec)
    spec.loader.exec_module(module)
    return module


def _off(name):
    return os.environ.get(name, "1").strip().lower() in ("0", "off", "no", "false")


class CustomBuildHook(BuildHookInterface):
    """Compile the plugin for standard wheels; editable wheels and sdists carry sources only."""

    PLUGIN_NAME = "custom"

    def initialize(self, version, build_data):
        self._temp = None
        if self.target_name != "wheel":
            return
        if version == "editable":
            self._say("editable install: the Hertz plugin is built into the cache on first use "
                      "(or now: openmm-granular build-plugin)")
            return
        if _off("GRANULAR_BUILD_PLUGIN"):
            self._say("not building the Hertz plugin (GRANULAR_BUILD_PLUGIN=0): a pure-Python "
                      "wheel")
            return
        build = _nativebuild()
        self._temp = tempfile.mkdtemp(prefix="granular-wheel-")
        out = Path(self._temp) / "lib"
        native = build.native_requested()
        try:
            info = build.compile_plugin(out, source=build.SOURCE, native=native,
                                        verbose=build._truthy("GRANULAR_BUILD_VERBOSE"))
        except (build.BuildFailed, ImportError, OSError) as error:
            self._say(f"the Hertz plugin was not built ({error}): a pure-Python wheel; the "
                      f"package will build it on first use where it can, or use the "
                      f"CustomNonbondedForce")
            return
        for path in sorted(out.iterdir()):
            if path.is_file():
                build_data["force_include"][str(path)] = f"{PACKAGE_LIB}/{path.name}"
        build_data["pure_python"] = False
        build_data["infer_tag"] = True
        if info["openmm_dist"]:
            build_data["dependencies"].append(f"openmm=={info['openmm_dist']}")
        self._say(f"built the Hertz plugin ({info['flags']}, OpenMM {info['openmm']}: "
                  f"{', '.join(info['libraries'])})")

    def finalize(self, version, build_data, artifact_path):
        if getattr(self, "_temp", None):
            shutil.rmtree(self._temp, ignore_errors=True)

    def _say(self, line):
        print(f"openmm-granular: {line}", file=sys.stderr, flush=True)
