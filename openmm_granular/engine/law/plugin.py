"""The native Hertz force: a C++ OpenMM plugin, built on first use, with a portable fallback.

The one-sided Hertz law of :mod:`openmm_granular.engine.law.forces` has two implementations:

``"custom"``
    An OpenMM ``CustomNonbondedForce`` (:func:`~.forces.hertz_force`): every platform, and
    the reference the plugin is tested against.
``"plugin"``
    ``HertzForce`` (``engine/cpp``): the same law in C++ over a Verlet neighbour list, in
    double precision, an OpenMM ``CustomCPPForceImpl`` (so every platform runs it); on
    OpenCL, CUDA and HIP in a device kernel (``cpp/CommonHertzKernel.cpp``) where that
    platform's device library was built (:func:`device_platforms`).  ``"auto"`` takes the
    device kernel where there is one, the custom force on a GPU without (:func:`resolve`).

Each GPU platform's optional device library is built beside the plugin where its OpenMM
library and SDK headers are found (``CL/opencl.h``, ``cuda.h``, ``hip/hip_runtime.h``).
The plugin is compiled with CMake against the headers and ``libOpenMM`` of the OpenMM
that Python imports (a wheel ships them in ``OpenMM.libs``), into a cache folder keyed by
the sources and the OpenMM version (``$GRANULAR_PLUGIN_CACHE``, default
``~/.cache/openmm-granular``), the first time it is asked for; ``openmm-granular
build-plugin`` does it ahead of time; where it cannot be (no compiler, CMake or headers)
the package says so once and uses the custom force.  ``$GRANULAR_CONTACT_FORCE`` (``auto``,
``custom``, ``plugin``: then it fails loudly) sets :func:`resolve`'s default.  Python makes
the force and the integrators through the plugin's SWIG wrapper, built beside it where SWIG
is found (:mod:`.plugin_api`; without it, through OpenMM's public XML serializer).
"""

from __future__ import annotations

import hashlib
import os
import shutil
import subprocess
import sys
import tempfile
import warnings
from pathlib import Path

import numpy as np
import openmm

from . import plugin_api

__all__ = ["CONTACT_FORCES", "SOURCE", "build", "load", "status", "resolve", "plugin_force",
           "read_plugin_force", "verlet_integrator", "is_native_verlet", "device_platforms",
           "device_kernel_count", "native_verlet", "PluginUnavailable"]

#: Accepted values of ``contact_force`` (``"auto"`` resolves to one of the other two).
CONTACT_FORCES = ("auto", "custom", "plugin")
#: The C++ sources of the plugin.
SOURCE = Path(__file__).resolve().parent.parent / "cpp"
#: Neighbour-list skin of the plugin force, in σ.
DEFAULT_SKIN = 0.3
#: Platforms on which the plugin runs on the host (the others need a device kernel).
HOST_PLATFORMS = ("Reference", "CPU")
_SUFFIX = ".so" if sys.platform != "darwin" else ".dylib"
LIBRARY = "libGranularHertz" + _SUFFIX
#: The GPU platforms a device library can be built for (``libGranularHertz<name>``).
DEVICE_PLATFORMS = ("OpenCL", "CUDA", "HIP")
#: The kernel a device library registers with its platform.
DEVICE_KERNEL = "CalcGranularHertzForce"


class PluginUnavailable(RuntimeError):
    """The native Hertz plugin could not be built or loaded here.

    Examples
    --------
    >>> issubclass(PluginUnavailable, RuntimeError)
    True
    """


_state = {"loaded": None, "error": None, "said": False, "said_host": False, "devices": {},
          "face": None}


def _openmm_prefix():
    return Path(openmm.version.openmm_library_path).parent


def _cpu_flags():
    import platform

    try:
        with open("/proc/cpuinfo") as info:
            flags = next((line for line in info if line.startswith(("flags", "Features"))), "")
    except OSError:
        flags = ""
    return platform.machine() + " " + flags


def _key():
    digest = hashlib.sha1()
    for path in sorted(SOURCE.rglob("*")):
        if path.suffix in (".cpp", ".h", ".txt", ".i"):
            digest.update(str(path.relative_to(SOURCE)).encode())
            digest.update(path.read_bytes())
    digest.update(" ".join(plugin_api.cmake_options()).encode())  # the wrapper's
    digest.update(openmm.version.full_version.encode())
    digest.update(str(_openmm_prefix()).encode())
    # which GPU platform libraries there are to build device kernels against
    plugins = _openmm_prefix() / "lib" / "plugins"
    digest.update(" ".join(sorted(p.name for p in plugins.glob("libOpenMM*"))).encode())
    digest.update(_cpu_flags().encode())  # it is compiled with -march=native
    return digest.hexdigest()[:16]


def _cache():
    root = os.environ.get("GRANULAR_PLUGIN_CACHE")
    root = Path(root) if root else Path.home() / ".cache" / "openmm-granular"
    return root / f"plugin-{_key()}"


def build(*, rebuild=False, verbose=False):
    """Compile the plugin (if it is not in the cache already) and return its path.

    Parameters
    ----------
    rebuild : bool
        Compile even if the cache holds a library for these sources and this OpenMM.
    verbose : bool
        Show CMake's and the compiler's output.

    Returns
    -------
    Path
        The shared library; the GPU platforms' device libraries, where they could be built,
        lie beside it.

    Raises
    ------
    PluginUnavailable
        No CMake or compiler, no OpenMM headers, or the build failed (its log attached).

    Examples
    --------
    Compiling needs CMake and takes seconds, so the example is not run here:

    >>> build().name  # doctest: +SKIP
    'libGranularHertz.so'
    """
    target = _cache() / LIBRARY
    if target.exists() and not rebuild:
        return target
    prefix = _openmm_prefix()
    if not (prefix / "include" / "openmm" / "internal" / "CustomCPPForceImpl.h").exists():
        raise PluginUnavailable(f"OpenMM's C++ headers are not under {prefix / 'include'}")
    cmake = shutil.which("cmake")
    if cmake is None:
        raise PluginUnavailable("cmake is not on PATH (pip install cmake, or apt install cmake)")
    target.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=target.parent, prefix="build-") as work:
        commands = [
            [cmake, "-S", str(SOURCE), "-B", work, f"-DOPENMM_DIR={prefix}",
             "-DCMAKE_BUILD_TYPE=Release", *plugin_api.cmake_options()],
            [cmake, "--build", work, "--parallel", "2"],
        ]
        for command in commands:
            done = subprocess.run(command, capture_output=not verbose, text=True)
            if done.returncode != 0:
                log = "" if verbose else (done.stdout or "")[-3000:] + (done.stderr or "")[-3000:]
                raise PluginUnavailable(f"building the Hertz plugin failed ({' '.join(command)}):\n"
                                        f"{log}")
        for name in [f"libGranularHertz{name}{_SUFFIX}" for name in DEVICE_PLATFORMS] + list(
                plugin_api.FILES):  # optional; published before the main library
            if (Path(work) / name).exists():
                os.replace(Path(work) / name, target.parent / name)
        built = Path(work) / LIBRARY
        os.replace(built, target)  # atomic: concurrent builders each publish a whole file
    return target


def load(*, allow_build=True):
    """Load the plugin into OpenMM (once per process), building it first if needed.

    Parameters
    ----------
    allow_build : bool
        Compile the plugin when the cache does not hold it.

    Returns
    -------
    Path
        The library loaded.

    Raises
    ------
    PluginUnavailable
        It could not be built or loaded (the reason is kept for :func:`status`).

    Examples
    --------
    >>> resolve("auto", "Reference") != "plugin" or load().is_file()  # where it loads
    True
    """
    if _state["loaded"] is not None:
        return _state["loaded"]
    try:
        path = build() if allow_build else _cache() / LIBRARY
        if not path.exists():
            raise PluginUnavailable(f"the plugin is not built ({path}); run "
                                    "`openmm-granular build-plugin`")
        try:
            openmm.Platform.loadPluginLibrary(str(path))
        except Exception as error:  # OpenMMException
            raise PluginUnavailable(f"OpenMM could not load {path}: {error}") from error
    except PluginUnavailable as error:
        _state["error"] = str(error)
        raise
    _state["loaded"], _state["error"] = path, None
    _load_devices(path.parent)
    _state["face"] = plugin_api.face(path.parent)
    return path


def _load_devices(folder):
    """Register the device kernels of the GPU platforms this OpenMM has (best effort)."""
    present = {openmm.Platform.getPlatform(i).getName()
               for i in range(openmm.Platform.getNumPlatforms())}
    for name in DEVICE_PLATFORMS:
        library = folder / f"libGranularHertz{name}{_SUFFIX}"
        if name not in present:
            _state["devices"][name] = f"OpenMM has no {name} platform here"
        elif not library.exists():
            _state["devices"][name] = f"not built (no {name} SDK headers when it was built)"
        else:
            try:
                openmm.Platform.loadPluginLibrary(str(library))
                _state["devices"][name] = str(library)
            except Exception as error:  # OpenMMException: e.g. no driver
                _state["devices"][name] = f"could not be loaded: {error}"


def device_platforms():
    """The GPU platforms on which the plugin force runs in a device kernel.

    Returns
    -------
    list of str
        Names of platforms with the plugin's kernel registered (loads the plugin if it
        can; empty where it cannot).

    Examples
    --------
    >>> set(device_platforms()) <= set(DEVICE_PLATFORMS)  # which: the machine's GPUs
    True
    """
    try:
        load()
    except PluginUnavailable:
        return []
    found = []
    for name in DEVICE_PLATFORMS:
        try:
            platform = openmm.Platform.getPlatformByName(name)
        except Exception:  # no such platform
            continue
        if platform.supportsKernels([DEVICE_KERNEL]):
            found.append(name)
    return found


def device_kernel_count():
    """How many Contexts of this process run a plugin force in a device kernel (a count).

    A Context on a GPU platform adds one when its ``HertzForce`` went to the device (not
    the host path); :class:`PluginUnavailable` without the plugin.  Returns an int.

    Examples
    --------
    >>> resolve("auto", "CPU") != "plugin" or device_kernel_count() >= 0  # needs the plugin
    True
    """
    load()
    try:
        return _state["face"].device_kernels()
    except RuntimeError as error:  # no wrapper
        raise PluginUnavailable(str(error)) from error


def status():
    """Which Hertz force this process gets, in words (loads the plugin if it can).

    Examples
    --------
    >>> status().startswith(("native HertzForce plugin", "CustomNonbondedForce"))
    True
    """
    try:
        path = load()
    except PluginUnavailable as error:
        return f"CustomNonbondedForce (the plugin is unavailable: {error})"
    kernels = device_platforms()
    devices = "; ".join(f"{name}: {'device kernel' if name in kernels else why}"
                        for name, why in _state["devices"].items())
    face = "SWIG wrapper" if _state["face"].name == "swig" else _state["face"].why
    return f"native HertzForce plugin ({path}; {face}); {devices}"


def resolve(contact_force=None, platform="CPU"):
    """The implementation a run will use: ``"custom"`` or ``"plugin"``.

    Parameters
    ----------
    contact_force : {"auto", "custom", "plugin"}, optional
        Default: ``$GRANULAR_CONTACT_FORCE``, else ``"auto"``: the plugin on Reference and
        CPU when it can be built (else the custom force, with one warning), and on a GPU
        platform when its device kernel is there (:func:`device_platforms`; else the
        custom force: the plugin's host path is slow on a GPU).
    platform : str
        The OpenMM platform the run will use.

    Returns
    -------
    str

    Raises
    ------
    ValueError
        An unknown ``contact_force``.
    PluginUnavailable
        ``"plugin"`` asked for and not available.

    Notes
    -----
    On a GPU the device kernel is preferred: the custom force keeps radii in single
    precision even in double mode (~1e-4 of the overlaps at P = 1e-6); the kernel keeps
    the platform's, at 0.61-0.76 of the custom force's time per step on OpenCL.

    Examples
    --------
    >>> resolve("custom", "CPU"), resolve("auto", "Reference") in ("custom", "plugin")
    ('custom', True)
    """
    if contact_force is None:
        contact_force = os.environ.get("GRANULAR_CONTACT_FORCE", "auto")
    if contact_force not in CONTACT_FORCES:
        raise ValueError(f"contact_force={contact_force!r} is unknown; use one of "
                         f"{CONTACT_FORCES} (or set $GRANULAR_CONTACT_FORCE to one)")
    if contact_force == "custom":
        return "custom"
    host = platform in HOST_PLATFORMS
    if contact_force == "plugin":
        load()
        if not host and platform not in device_platforms() and not _state["said_host"]:
            _state["said_host"] = True
            why = _state["devices"].get(platform, "not a platform the plugin knows")
            warnings.warn(f"openmm-granular: the plugin's HertzForce has no {platform} device "
                          f"kernel here ({why}): positions go to the host and forces back "
                          f"every step", stacklevel=2)
        return "plugin"
    try:
        load()
    except PluginUnavailable as error:
        if host and not _state["said"]:
            _state["said"] = True
            warnings.warn(f"openmm-granular: using the CustomNonbondedForce for the Hertz "
                          f"contacts (slower on {platform}): {error}", stacklevel=2)
        return "custom"
    return "plugin" if host or platform in device_platforms() else "custom"


def plugin_force(radii, *, K=1.0, alpha=2.5, periodic=False, skin=DEFAULT_SKIN, threads=1,
                 device=True):
    """The Hertz law as the native ``HertzForce`` (named ``HertzContact``).

    Parameters
    ----------
    radii : array_like, shape (n,)
        Per-particle radius R_i, in σ.
    K : float
        Energy scale, in K (1 in reduced units).
    alpha : float
        Exponent, dimensionless (5/2 Hertz, 2 harmonic).
    periodic : bool
        Minimum image in the context's box (its third vector must lie along z).
    skin : float
        Verlet-list skin, in σ: pairs closer than R_i + R_j + skin are listed, and the list
        is rebuilt when a grain has moved skin/2.
    threads : int
        Threads of the pair loop (1: serial).  The sum over threads is in a
        fixed order, so a run is reproducible for a given count.
    device : bool
        On a GPU platform with a device kernel (:func:`device_platforms`), run there;
        False keeps the host path (positions to the host, forces back, every step).

    Returns
    -------
    openmm.Force
        Add it to a System like any other force.

    Raises
    ------
    PluginUnavailable
        The plugin cannot be built or loaded here.

    Examples
    --------
    >>> resolve("auto", "CPU") != "plugin" or plugin_force([0.5]).getName() == "HertzContact"
    True
    """
    radii = np.asarray(radii, float)
    if not (np.isfinite(skin) and skin > 0):
        raise ValueError(f"skin={skin!r} must be a neighbour-list skin > 0 (in σ)")
    if int(threads) != threads or threads < 1:
        raise ValueError(f"threads={threads!r} must be an integer >= 1")
    load()
    return _state["face"].force(radii, K, alpha, periodic, skin, threads, device)


def read_plugin_force(force):
    """The parameters of a ``HertzForce`` (its getters, or its XML), or None for any other force.

    Parameters
    ----------
    force : openmm.Force

    Returns
    -------
    dict or None
        ``radii`` (ndarray, σ), ``K``, ``alpha``, ``periodic``, ``skin``, ``threads``,
        ``device``.

    Examples
    --------
    >>> read_plugin_force(openmm.NonbondedForce()) is None  # not a HertzForce
    True
    """
    if _state["face"] is None:
        return None  # no plugin loaded: no HertzForce either
    return _state["face"].read_force(force)


def verlet_integrator(dt, *, synchronous=False):
    """Verlet in the plugin, one tight loop: leapfrog, or velocity Verlet (synchronous).

    Leapfrog is ``openmm.VerletIntegrator``'s scheme and velocity convention (a State's
    velocities lag its positions by dt/2); ``synchronous=True`` is velocity Verlet, the
    same positions with v(t) in the State, so a reporter needs no forces to read it (the
    step keeps f(t + dt) for the next).  Reference and CPU only; constraints and virtual
    sites are refused.  A few ns per particle and step (OpenMM's reference leapfrog: ~24).

    Parameters
    ----------
    dt : float
        Time step, in τ (reduced units).
    synchronous : bool
        Velocity Verlet (v(t) in the State) instead of leapfrog.

    Returns
    -------
    openmm.Integrator

    Raises
    ------
    PluginUnavailable
        The plugin cannot be built or loaded here.

    Examples
    --------
    >>> resolve("auto", "CPU") != "plugin" or is_native_verlet(verlet_integrator(0.01))
    True
    """
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt={dt!r} must be a finite time step > 0 (in τ)")
    load()
    return _state["face"].verlet(dt, synchronous)


def is_native_verlet(integrator, *, synchronous=None):
    """Whether an integrator is the plugin's Verlet (:func:`verlet_integrator`).

    Parameters
    ----------
    integrator : openmm.Integrator
    synchronous : bool, optional
        Only its velocity Verlet (True) or only its leapfrog (False); either if None.

    Examples
    --------
    >>> is_native_verlet(openmm.VerletIntegrator(0.01))
    False
    """
    form = None if _state["face"] is None else _state["face"].verlet_form(integrator)
    return form is not None and (synchronous is None or form == synchronous)


def native_verlet(integrator):
    """The plugin's Verlet behind ``integrator`` with its report entry points typed
    (``cpp/python/granularplugin.i``), or None: another integrator, or no wrapper here.

    Examples
    --------
    >>> native_verlet(openmm.VerletIntegrator(0.01)) is None
    True
    """
    return None if _state["face"] is None else _state["face"].typed(integrator)
