"""Where the native Hertz plugin's libraries come from: compiled at install, or into a cache.

One definition of the build and of its check, used by the wheel's build hook
(``hatch_build.py``, which loads this file on its own: the standard library only, OpenMM
imported inside the functions that need it) and by :mod:`openmm_granular.engine.law.plugin` at
run time.

A build (:func:`compile_plugin`) runs CMake on ``cpp/`` against the headers and
``libOpenMM`` of the OpenMM that Python imports (and its SWIG wrapper for this Python,
:func:`wrapper_options`), for the compiler's portable baseline
(x86-64 on amd64) unless ``$GRANULAR_NATIVE`` asks for this machine's CPU
(``-march=native``), and writes ``build-info.json`` beside the libraries: the OpenMM
version, the flags, the sources' digest and each library's sha256.  :func:`check` compares
those with the running OpenMM, the sources and the files before anything is loaded: a
truncated or damaged library is never handed to the dynamic loader (that dies with SIGBUS).

The libraries live in :data:`INSTALLED` (``cpp/lib``, put there by ``pip install .`` or a
wheel) or in the cache (:func:`cache_root`: ``$GRANULAR_PLUGIN_CACHE``, else
``$XDG_CACHE_HOME/openmm-granular``, else ``~/.cache/openmm-granular``).
"""

from __future__ import annotations

import fcntl
import hashlib
import json
import os
import re
import shutil
import subprocess
import sys
import tempfile
from pathlib import Path

#: The plugin's C++ sources and CMake files (OpenMM's example-plugin layout).
SOURCE = Path(__file__).resolve().parents[1] / "cpp"
#: Where an install puts the compiled libraries (ignored by git).
INSTALLED = SOURCE / "lib"
#: The file that describes a build, beside its libraries.
BUILD_INFO = "build-info.json"
_SUFFIX = ".so" if sys.platform != "darwin" else ".dylib"
#: The plugin's library (the force, the integrator, their serialization).
LIBRARY = "libGranularHertz" + _SUFFIX
#: The GPU platforms a device library can be built for (``libGranularHertz<name>``).
DEVICE_PLATFORMS = ("OpenCL", "CUDA", "HIP")
#: Every library a build may make, the plugin's first.
LIBRARIES = (LIBRARY,) + tuple(f"libGranularHertz{name}{_SUFFIX}" for name in DEVICE_PLATFORMS)
#: The plugin's SWIG wrapper (``cpp/python``), built beside the libraries where SWIG is
#: found: its module and its extension (CMake names it ``.so``).
WRAPPER = ("granularplugin.py", "_granularplugin.so")
#: What the sources' digest covers (C++, CMake, SWIG interface files), in every folder of
#: ``cpp/`` but ``lib/``.
SOURCE_SUFFIXES = (".cpp", ".h", ".hpp", ".txt", ".cmake", ".in", ".i")


class BuildFailed(RuntimeError):
    """The plugin could not be compiled here; the message says why in one line.

    Examples
    --------
    >>> str(BuildFailed("no cmake"))
    'no cmake'
    """


def _truthy(name):
    return os.environ.get(name, "").strip().lower() in ("1", "on", "true", "yes")


def native_requested():
    """Whether ``$GRANULAR_NATIVE`` asks for a build tuned to this CPU (``-march=native``).

    Returns
    -------
    bool

    Examples
    --------
    >>> isinstance(native_requested(), bool)
    True
    """
    return _truthy("GRANULAR_NATIVE")


def sources_digest(source=SOURCE):
    """sha256 of the plugin's sources: every file of :data:`SOURCE_SUFFIXES` under ``source``.

    Parameters
    ----------
    source : path-like
        The ``cpp`` folder; its ``lib/`` (the built libraries), hidden, ``build*`` (CMake
        build trees, ignored by git, so not in a wheel) and ``__pycache__`` folders are left
        out.

    Returns
    -------
    str
        64 hexadecimal digits; the files' paths relative to ``source`` are part of it.

    Examples
    --------
    >>> len(sources_digest())
    64
    """
    source = Path(source)
    digest = hashlib.sha256()
    for path in sorted(source.rglob("*")):
        relative = path.relative_to(source)
        skip = relative.parts[0] == "lib" or path.name == "CMakeCache.txt" or any(
            part.startswith((".", "build")) or part == "__pycache__"
            for part in relative.parts[:-1])
        if skip or not path.is_file() or path.suffix not in SOURCE_SUFFIXES:
            continue
        digest.update(relative.as_posix().encode() + b"\0")
        digest.update(path.read_bytes() + b"\0")
    return digest.hexdigest()


def file_sha256(path):
    """sha256 of a file's bytes (read in blocks).

    Examples
    --------
    >>> len(file_sha256(__file__))
    64
    """
    digest = hashlib.sha256()
    with open(path, "rb") as handle:
        for block in iter(lambda: handle.read(1 << 20), b""):
            digest.update(block)
    return digest.hexdigest()


def openmm_prefix():
    """The prefix of the OpenMM that Python imports (its ``include/`` and ``lib/``).

    Examples
    --------
    >>> (openmm_prefix() / "lib").is_dir()
    True
    """
    import openmm.version

    return Path(openmm.version.openmm_library_path).parent


def find_swig():
    """The SWIG that builds the wrapper, or None: the ``swig`` package's next to this
    Python (``pip install swig``), else the one on PATH.

    Examples
    --------
    >>> find_swig() is None or "swig" in find_swig()
    True
    """
    beside = Path(sys.executable).parent / "swig"
    return str(beside) if beside.exists() else shutil.which("swig")


def openmm_swig():
    """The SWIG version that wrote openmm's own wrapper (its ``openmm.py`` says), or "".

    The wrapper shares SWIG's runtime type table with openmm's ``_openmm`` only where both
    come from SWIG of one runtime generation (4.4 made it version 5).

    Examples
    --------
    >>> openmm_swig() == "" or openmm_swig()[0].isdigit()
    True
    """
    import openmm

    try:
        with open(Path(openmm.__file__).with_name("openmm.py")) as source:
            head = [next(source, "") for _ in range(3)]
    except OSError:
        return ""
    found = re.search(r"^# Version (\d+(?:\.\d+)*)", "".join(head), re.MULTILINE)
    return found.group(1) if found else ""


def wrapper_options():
    """The CMake options of the wrapper's build: on, for this Python, the SWIG of openmm's
    wrapper (:func:`openmm_swig`), and :func:`find_swig` if found.

    Examples
    --------
    >>> wrapper_options()[:2] == ["-DGRANULAR_PYTHON=ON", f"-DPython3_EXECUTABLE={sys.executable}"]
    True
    """
    found = find_swig()
    return (["-DGRANULAR_PYTHON=ON", f"-DPython3_EXECUTABLE={sys.executable}",
             f"-DGRANULAR_OPENMM_SWIG={openmm_swig()}"]
            + ([f"-DSWIG_EXECUTABLE={found}"] if found else []))


def cache_root():
    """The folder of the plugin's cached builds.

    ``$GRANULAR_PLUGIN_CACHE`` if set, else ``$XDG_CACHE_HOME/openmm-granular``, else
    ``~/.cache/openmm-granular``.  Returns a Path (it may not exist yet).

    Examples
    --------
    >>> cache_root().name != ""
    True
    """
    root = os.environ.get("GRANULAR_PLUGIN_CACHE")
    if root:
        return Path(root)
    xdg = os.environ.get("XDG_CACHE_HOME")
    base = Path(xdg) if xdg and Path(xdg).is_absolute() else Path.home() / ".cache"
    return base / "openmm-granular"


def _cpu_flags():
    import platform

    try:
        with open("/proc/cpuinfo") as info:
            flags = next((line for line in info if line.startswith(("flags", "Features"))), "")
    except OSError:
        flags = ""
    return platform.machine() + " " + flags


def cache_folder(*, native=None):
    """The cache folder of a build for these sources, this OpenMM and these flags.

    Parameters
    ----------
    native : bool, optional
        A build for this CPU (its flags are then part of the key); default
        :func:`native_requested`.

    Returns
    -------
    Path
        ``cache_root() / "plugin-<key>"``.

    Examples
    --------
    >>> cache_folder().name.startswith("plugin-")
    True
    """
    import openmm.version

    native = native_requested() if native is None else native
    digest = hashlib.sha256()
    digest.update(sources_digest().encode())
    digest.update(openmm.version.full_version.encode())
    prefix = openmm_prefix()
    digest.update(str(prefix).encode())
    # which GPU platform libraries there are to build device kernels against
    plugins = prefix / "lib" / "plugins"
    digest.update(" ".join(sorted(p.name for p in plugins.glob("libOpenMM*"))).encode())
    digest.update((b"native " + _cpu_flags().encode()) if native else b"portable")
    # the wrapper: an extension for this Python, made by this SWIG (or none without one)
    digest.update(f"{sys.implementation.cache_tag} {find_swig()}".encode())
    return cache_root() / f"plugin-{digest.hexdigest()[:16]}"


def check(folder, *, source=SOURCE):
    """Why the build in ``folder`` must not be loaded here, or None where it may.

    The build must have its ``build-info.json``, have been made for the running OpenMM
    (its full version) and from these sources, and each library's bytes must have the
    sha256 recorded when the build finished (so a truncated file is never loaded).

    Parameters
    ----------
    folder : path-like
        A build's folder (:data:`INSTALLED` or a :func:`cache_folder`).
    source : path-like
        The sources it must have been built from.

    Returns
    -------
    str or None
        The reason in words, or None.

    Examples
    --------
    >>> check("/nonexistent")
    'no build there (/nonexistent/build-info.json is missing)'
    """
    import openmm.version

    folder = Path(folder)
    try:
        info = json.loads((folder / BUILD_INFO).read_text())
        libraries = dict(info["libraries"])
    except FileNotFoundError:
        return f"no build there ({folder / BUILD_INFO} is missing)"
    except (OSError, ValueError, KeyError, TypeError) as error:
        return f"{folder / BUILD_INFO} is damaged ({error})"
    running = openmm.version.full_version
    if info.get("openmm") != running:
        return f"it was built against OpenMM {info.get('openmm')}, this is OpenMM {running}"
    if info.get("sources") != sources_digest(source):
        return f"it was built from other sources than those in {Path(source)}"
    if LIBRARY not in libraries:
        return f"{BUILD_INFO} lists no {LIBRARY}"
    for name, expected in libraries.items():
        try:
            actual = file_sha256(folder / name)
        except OSError as error:
            return f"{folder / name} cannot be read ({error})"
        if actual != expected:
            return f"{folder / name} is damaged (its sha256 is not the one of its build)"
    return None


def find_cmake():
    """The ``cmake`` executable: PyPI's ``cmake`` package where installed, else PATH's.

    Raises
    ------
    BuildFailed
        There is none.

    Examples
    --------
    >>> try:
    ...     _ = find_cmake()
    ... except BuildFailed as error:
    ...     assert "cmake" in str(error)
    """
    try:
        import cmake  # PyPI's cmake (a build requirement of the wheel)

        found = Path(cmake.CMAKE_BIN_DIR) / "cmake"
        if found.is_file():
            return str(found)
    except (ImportError, AttributeError):
        pass
    found = shutil.which("cmake")
    if found is None:
        raise BuildFailed("no cmake (pip install cmake, or apt install cmake)")
    return found


def find_compiler():
    """The C++ compiler CMake will use: ``$CXX``, else ``c++``, ``g++`` or ``clang++``.

    Raises
    ------
    BuildFailed
        There is none on PATH.

    Examples
    --------
    >>> try:
    ...     _ = find_compiler()
    ... except BuildFailed as error:
    ...     assert "compiler" in str(error)
    """
    cxx = os.environ.get("CXX", "").split()
    if cxx:
        found = shutil.which(cxx[0])
        if found is None:
            raise BuildFailed(f"no C++ compiler (CXX={cxx[0]} is not an executable)")
        return found
    for name in ("c++", "g++", "clang++"):
        found = shutil.which(name)
        if found:
            return found
    raise BuildFailed("no C++ compiler on PATH (c++, g++ or clang++; or set CXX)")


def _run(command, verbose):
    done = subprocess.run(command, capture_output=not verbose, text=True)
    if done.returncode != 0:
        log = (done.stdout or "") + (done.stderr or "")
        errors = [line.strip() for line in log.splitlines() if "error" in line.lower()]
        last = errors or [line.strip() for line in log.splitlines() if line.strip()]
        why = last[0] if errors else (last[-1] if last else f"exit status {done.returncode}")
        raise BuildFailed(f"`{Path(command[0]).name} {command[1]}` failed: {why}")


def compile_plugin(out, *, source=SOURCE, native=False, verbose=False, jobs=None):
    """Compile the plugin from ``source`` and publish its libraries into ``out``.

    CMake configures and builds in a scratch folder beside ``out``; the libraries are then
    moved into ``out`` (each by one rename, device libraries first) and ``build-info.json``
    last, so :func:`check` accepts the folder only once every library is whole.

    Parameters
    ----------
    out : path-like
        The build's folder (made if missing; its earlier libraries are replaced).
    source : path-like
        The ``cpp`` folder.
    native : bool
        Compile for this machine's CPU (``-DGRANULAR_NATIVE=ON``) instead of the portable
        baseline.
    verbose : bool
        Show CMake's and the compiler's output.
    jobs : int, optional
        Parallel compile jobs, a count (default: the CPU count).

    Returns
    -------
    dict
        What ``build-info.json`` holds.

    Raises
    ------
    BuildFailed
        No cmake, compiler or OpenMM headers, or the build failed (the first error line).

    Examples
    --------
    Compiling takes about a minute, so the example is not run here:

    >>> compile_plugin("/tmp/granular-plugin")["flags"]  # doctest: +SKIP
    'portable'
    """
    import openmm.version
    from importlib.metadata import PackageNotFoundError, version

    source, out = Path(source), Path(out)
    cmake, compiler = find_cmake(), find_compiler()
    prefix = openmm_prefix()
    if not (prefix / "include" / "openmm" / "internal" / "CustomCPPForceImpl.h").exists():
        raise BuildFailed(f"OpenMM's C++ headers are not under {prefix / 'include'}")
    try:
        dist = version("openmm")
    except PackageNotFoundError:  # an OpenMM built from source, without its metadata
        dist = None
    out.parent.mkdir(parents=True, exist_ok=True)
    with tempfile.TemporaryDirectory(dir=out.parent, prefix="build-") as work:
        _run([cmake, "-S", str(source), "-B", work, f"-DOPENMM_DIR={prefix}",
              "-DCMAKE_BUILD_TYPE=Release", f"-DGRANULAR_NATIVE={'ON' if native else 'OFF'}",
              f"-DCMAKE_CXX_COMPILER={compiler}", *wrapper_options()], verbose)
        _run([cmake, "--build", work, "--parallel", str(jobs or os.cpu_count() or 2)], verbose)
        built = [name for name in LIBRARIES + WRAPPER if (Path(work) / name).is_file()]
        if LIBRARY not in built:
            raise BuildFailed(f"CMake built no {LIBRARY}")
        out.mkdir(parents=True, exist_ok=True)
        (out / BUILD_INFO).unlink(missing_ok=True)  # the folder is not a build until the end
        for name in set(LIBRARIES + WRAPPER) - set(built):  # an earlier build's, not this one's
            (out / name).unlink(missing_ok=True)
        libraries = {}
        for name in built[1:] + built[:1]:  # the device libraries and wrapper, then the plugin
            libraries[name] = file_sha256(Path(work) / name)
            os.replace(Path(work) / name, out / name)
    info = {"openmm": openmm.version.full_version, "openmm_dist": dist,
            "flags": "native" if native else "portable", "compiler": compiler,
            "libraries": {name: libraries[name] for name in built},
            "sources": sources_digest(source)}
    text = json.dumps(info, indent=2) + "\n"
    with tempfile.NamedTemporaryFile("w", dir=out, prefix=".build-info-", delete=False) as handle:
        handle.write(text)
    os.replace(handle.name, out / BUILD_INFO)
    return info


def cached_build(*, rebuild=False, verbose=False):
    """The cache's build of the plugin: made if it is missing, unsound, or asked for.

    The build of :func:`cache_folder` is kept where :func:`check` accepts it; one it refuses
    (another OpenMM, a damaged library, an interrupted build) is set aside (renamed
    ``<folder>.damaged-<pid>-<n>``, never overwritten in place: a process may have it
    loaded) and made again.  One process builds at a time (an ``flock`` on a lock file
    beside the folder); the others wait, then take its build.

    Parameters
    ----------
    rebuild : bool
        Make it again even if the cache holds a sound build.
    verbose : bool
        Show CMake's and the compiler's output.

    Returns
    -------
    tuple
        The library's path, and None or a line saying which unsound build was set aside.

    Raises
    ------
    BuildFailed
        The cache folder is not writable, or the build failed (:func:`compile_plugin`).

    Examples
    --------
    Compiling takes about a minute, so the example is not run here:

    >>> cached_build()[0].name  # doctest: +SKIP
    'libGranularHertz.so'
    """
    folder = cache_folder()
    try:
        folder.parent.mkdir(parents=True, exist_ok=True)
        lock = open(folder.parent / f"{folder.name}.lock", "a")
    except OSError as error:
        raise BuildFailed(f"the plugin cache {folder.parent} is not writable "
                          f"({error.strerror or error}); set $GRANULAR_PLUGIN_CACHE (or "
                          f"$XDG_CACHE_HOME) to a writable folder") from error
    aside = None
    with lock:
        fcntl.flock(lock, fcntl.LOCK_EX)  # released when the file is closed
        why = check(folder)
        if why is None and not rebuild:
            return folder / LIBRARY, None
        if folder.exists():
            moved = _set_aside(folder, "replaced" if why is None else "damaged")
            if not rebuild:
                aside = (f"the cached Hertz plugin was not usable ({why}): set aside as "
                         f"{moved.name}, building it again")
        try:
            compile_plugin(folder, native=native_requested(), verbose=verbose)
        except OSError as error:
            raise BuildFailed(f"building the Hertz plugin into {folder} failed "
                              f"({error})") from error
    return folder / LIBRARY, aside


def _set_aside(folder, why):
    for count in range(1000):
        aside = folder.with_name(f"{folder.name}.{why}-{os.getpid()}-{count}")
        if not aside.exists():
            os.replace(folder, aside)
            return aside
    raise BuildFailed(f"cannot set the unsound plugin build {folder} aside")
