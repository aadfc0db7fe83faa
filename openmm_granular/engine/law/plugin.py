"""The native Hertz force: a C++ OpenMM plugin, built at install or on first use, with a fallback.

The one-sided Hertz law of :mod:`openmm_granular.engine.law.forces` has two implementations:

``"custom"``
    An OpenMM ``CustomNonbondedForce`` (:func:`~.forces.hertz_force`): every platform, and
    the reference the plugin is tested against.
``"plugin"``
    ``HertzForce`` (``engine/cpp``): the same law in C++ over a Verlet neighbour list, in
    double precision, for 2D and 3D packings (:func:`plugin_force`'s ``dim``), an OpenMM ``CustomCPPForceImpl`` (so every platform runs it); on
    OpenCL, CUDA and HIP in a device kernel (``cpp/platforms/common``) where that
    platform's device library was built (:func:`device_platforms`).  ``"auto"`` takes the
    device kernel where there is one, the custom force on a GPU without (:func:`resolve`).

Each GPU platform's optional device library is built beside the plugin where its OpenMM
library and SDK headers are found (``CL/opencl.h``, ``cuda.h``, ``hip/hip_runtime.h``).
``pip install .`` (or a wheel) compiles the plugin for a portable baseline into
``engine/cpp/lib`` (:mod:`~openmm_granular.engine.law.nativebuild`); :func:`load` takes that
library where its ``build-info.json`` names the running OpenMM and its sha256 is the
file's.  Otherwise (an editable install, another OpenMM, ``$GRANULAR_NATIVE=1`` for this
CPU) it says why and compiles the plugin with CMake against the OpenMM that Python imports
into a cache folder keyed by the sources and the OpenMM version
(:func:`~.nativebuild.cache_root`: ``$GRANULAR_PLUGIN_CACHE``, else
``$XDG_CACHE_HOME/openmm-granular``, else ``~/.cache/openmm-granular``), the first time it
is asked for; ``openmm-granular build-plugin`` does it ahead of time.  A library is checked
against its recorded sha256 before it is loaded; a damaged cached build is set aside and
made again.  Where the plugin cannot be had (no compiler, CMake or headers, an unwritable
cache) the package says so once and uses the custom force.  ``$GRANULAR_CONTACT_FORCE``
(``auto``, ``custom``, ``plugin``: then it fails loudly) sets :func:`resolve`'s default.
Python makes the force and the integrators through the plugin's SWIG wrapper, built beside
it where SWIG is found (:mod:`.plugin_api`; without it, through OpenMM's public XML
serializer).
"""

from __future__ import annotations

import os
import warnings

import numpy as np
import openmm

from . import nativebuild, plugin_api

__all__ = ["CONTACT_FORCES", "SOURCE", "build", "load", "status", "resolve", "plugin_force",
           "read_plugin_force", "verlet_integrator", "is_native_verlet", "device_platforms",
           "device_kernel_count", "native_verlet", "face_name", "PluginUnavailable"]

#: Accepted values of ``contact_force`` (``"auto"`` resolves to one of the other two).
CONTACT_FORCES = ("auto", "custom", "plugin")
#: The C++ sources of the plugin (OpenMM's example-plugin layout: openmmapi/, platforms/,
#: serialization/, tests/).
SOURCE = nativebuild.SOURCE
#: Neighbour-list skin of the plugin force, in σ.
DEFAULT_SKIN = 0.3
#: Platforms on which the plugin runs on the host (the others need a device kernel).
HOST_PLATFORMS = ("Reference", "CPU")
#: The plugin's library (the force, the integrator, their serialization).
LIBRARY = nativebuild.LIBRARY
#: The GPU platforms a device library can be built for (``libGranularHertz<name>``).
DEVICE_PLATFORMS = nativebuild.DEVICE_PLATFORMS
#: The kernel a device library registers with its platform.
DEVICE_KERNEL = "CalcGranularHertzForce"


class PluginUnavailable(RuntimeError):
    """The native Hertz plugin could not be built or loaded here.

    Examples
    --------
    >>> issubclass(PluginUnavailable, RuntimeError)
    True
    """


_state = {"loaded": None, "error": None, "said": False, "said_host": False,
          "said_installed": False, "said_damaged": False, "devices": {}, "face": None}


def _say_once(key, message):
    if not _state["said_" + key]:
        _state["said_" + key] = True
        warnings.warn(f"openmm-granular: {message}", stacklevel=3)


def build(*, rebuild=False, verbose=False):
    """Compile the plugin into the cache (unless a sound build is there) and return its path.

    A cached build is used when :func:`~.nativebuild.check` accepts it (this OpenMM, these
    sources, every library's sha256 the one recorded); one it refuses is set aside and made
    again, with one warning (:func:`~.nativebuild.cached_build`).

    Parameters
    ----------
    rebuild : bool
        Compile even if the cache holds a sound build for these sources and this OpenMM.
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
        No CMake or compiler, no OpenMM headers, an unwritable cache folder, or the build
        failed (its first error line).

    Examples
    --------
    Compiling needs CMake and takes about a minute, so the example is not run here:

    >>> build().name  # doctest: +SKIP
    'libGranularHertz.so'
    """
    try:
        path, aside = nativebuild.cached_build(rebuild=rebuild, verbose=verbose)
    except nativebuild.BuildFailed as error:
        raise PluginUnavailable(f"the Hertz plugin could not be built: {error}") from error
    if aside:
        _say_once("damaged", aside)
    return path


def _library(allow_build):
    """The library to load: the installed one where it fits, else the cache's."""
    installed = nativebuild.INSTALLED
    if not nativebuild.native_requested():
        why = nativebuild.check(installed)
        if why is None:
            return installed / LIBRARY
        if installed.exists():
            instead = "building it into the cache" if allow_build else "the cache's build"
            _say_once("installed", f"the installed Hertz plugin ({installed}) is not used: "
                                   f"{why}; {instead} instead")
    if allow_build:
        return build()
    folder = nativebuild.cache_folder()
    why = nativebuild.check(folder)
    if why is not None:
        raise PluginUnavailable(f"the plugin is not built in {folder} ({why}); run "
                                "`openmm-granular build-plugin`")
    return folder / LIBRARY


def load(*, allow_build=True):
    """Load the plugin into OpenMM (once per process), building it first if needed.

    The installed library (``pip install .``) is loaded where it was built for the running
    OpenMM and is whole; else the cache's, built first if ``allow_build``.  No library is
    loaded before its sha256 is checked.

    Parameters
    ----------
    allow_build : bool
        Compile the plugin when neither the install nor the cache holds a sound build.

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
        path = _library(allow_build)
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
        library = folder / nativebuild.LIBRARIES[1 + DEVICE_PLATFORMS.index(name)]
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
                 device=True, damping=None, dim=2):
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
        Minimum image in the context's box (in 2D its third vector must lie along z; in 3D
        any reduced box).
    skin : float
        Verlet-list skin, in σ: pairs closer than R_i + R_j + skin are listed, and the list
        is rebuilt when a grain has moved skin/2.
    threads : int
        Threads of the step (1: serial): the pair loop, the list's checks and, with the
        plugin's integrators, their loops, each thread on a contiguous share of the
        grains.  Below 1000 grains a thread the step runs on one (threads do not pay
        there), and where another job holds the cores it runs on one for a while (the
        step measures whether its threads pay).  Every grain's forces are summed in the serial order, so that any number
        of threads gives the trajectory of one, to the bit.
    device : bool
        On a GPU platform with a device kernel (:func:`device_platforms`), run there;
        False keeps the host path (positions to the host, forces back, every step).
    damping : Damping, optional
        The contacts' normal damping (:mod:`~openmm_granular.engine.law.damping`; default none).  A damped force runs
        only under the plugin's velocity Verlet on Reference or CPU (its Context refuses
        anything else).
    dim : {2, 3}
        The packing's dimension (a count of axes): 2, disks in the plane z = 0 (the
        neighbour list's cells in the plane), or 3, spheres in space (its cells in
        space).  The pair loop, its SIMD lanes, the damping, the threads and the device
        kernel are the same for both; the integrator's native report reads are 2D only
        (a 3D force's reports go through an OpenMM State).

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
    >>> resolve("auto", "CPU") != "plugin" or read_plugin_force(plugin_force([0.5], dim=3))["dim"]
    3
    """
    radii = np.asarray(radii, float)
    if dim not in (2, 3):
        raise ValueError(f"dim={dim!r} must be 2 (disks in a plane) or 3 (spheres in space)")
    if not (np.isfinite(skin) and skin > 0):
        raise ValueError(f"skin={skin!r} must be a neighbour-list skin > 0 (in σ)")
    if int(threads) != threads or threads < 1:
        raise ValueError(f"threads={threads!r} must be an integer >= 1")
    load()
    return _state["face"].force(radii, K, alpha, periodic, skin, threads, device, damping, dim)


def read_plugin_force(force):
    """The parameters of a ``HertzForce`` (its getters, or its XML), or None for any other force.

    Parameters
    ----------
    force : openmm.Force

    Returns
    -------
    dict or None
        ``radii`` (ndarray, σ), ``K``, ``alpha``, ``periodic``, ``skin``, ``threads``,
        ``device``, ``damping`` (the arguments of a :class:`~openmm_granular.engine.law.damping.Damping`, or None),
        ``dim`` (2 or 3; 2 for a force serialised before the plugin had 3D).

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


def face_name():
    """How Python reaches the loaded plugin: ``"swig"`` (its wrapper), ``"xml"`` (OpenMM's
    serializer), or None (no plugin loaded).

    Examples
    --------
    >>> resolve("auto", "CPU") != "plugin" or face_name() in ("swig", "xml")
    True
    """
    return None if _state["face"] is None else _state["face"].name


def native_verlet(integrator):
    """The plugin's Verlet behind ``integrator`` with its report entry points typed
    (``cpp/python/granularplugin.i``), or None: another integrator, or no wrapper here.

    Examples
    --------
    >>> native_verlet(openmm.VerletIntegrator(0.01)) is None
    True
    """
    return None if _state["face"] is None else _state["face"].typed(integrator)
