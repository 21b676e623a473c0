"""The one door to Numba: ``from flexarm.jit import njit`` (and ``overload``, ``jit.types`` for a
function whose compiled body depends on an argument's type; ``njit_borrowing`` for a hot function
that only reads and writes the arrays it is given).

Numba is imported when the first kernel is called or compiled, not when a module that defines
kernels is imported: a decorated function is a :class:`Kernel` that makes its Numba dispatcher on
first use. Commands that need no kernel (``flexarm check``) never load Numba, and a process only
builds the dispatchers it calls (a kernel loaded from the disk cache never types its callees).
Numba learns the :class:`Kernel` type through its ``numba_extensions`` entry point (pyproject),
so Numba code outside flexarm may call flexarm's kernels like its own.

Loading Numba keys its disk cache to the package's source (a cached kernel inlines the functions
it calls from other files, so any edit must recompile everything once).
"""

from __future__ import annotations

import os
import shutil
import zlib
from pathlib import Path

__all__ = ["njit", "njit_borrowing", "overload", "Kernel", "is_compiled", "has_disk_cache",
           "cache_folder", "numba_module", "named", "short_hash", "SOURCE_HASH"]

_PACKAGE = Path(__file__).resolve().parent


def short_hash(text: str) -> str:
    """Eight hex digits of a checksum of ``text`` (CRC-32: names folders and files, not a
    secret; zlib is already loaded where hashlib would add OpenSSL's 2 ms to every process)."""
    return f"{zlib.crc32(text.encode()):08x}"


def _source_hash() -> str:
    """A hash of every .py file of the package: its name, size and modification time, the stamp
    Numba's own cache checks a source file by (an edit anywhere changes it; reading and hashing
    the contents cost 3 ms of every process's start)."""
    stamps = []
    for folder, subfolders, files in os.walk(_PACKAGE):
        subfolders[:] = sorted(name for name in subfolders if name != "__pycache__")
        for name in sorted(name for name in files if name.endswith(".py")):
            path = os.path.join(folder, name)
            stat = os.stat(path)
            stamps.append(f"{os.path.relpath(path, _PACKAGE)}:{stat.st_size}:{stat.st_mtime_ns}")
    return short_hash("\n".join(stamps))


SOURCE_HASH = _source_hash()


def _source_cache_folder() -> Path | None:
    """The disk-cache folder of this source version: ``__pycache__/numba-<source hash>``, or None
    where the user's NUMBA_CACHE_DIR wins (or the install is read-only).

    Numba stamps a cached function with its own file only, but it compiles the functions it
    calls (in other files) into it: after an edit to ``radau.py`` alone, ``simulate.py``'s
    cached loop would still run the old Radau code. One folder per source version makes any
    edit recompile everything once."""
    if os.environ.get("NUMBA_CACHE_DIR"):
        return None
    folder = _PACKAGE / "__pycache__" / f"numba-{SOURCE_HASH}"
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError:
        return None   # a read-only install: Numba's own fallback locations apply
    return folder


_CACHE_FOLDER = _source_cache_folder()


def cache_folder() -> Path | None:
    """Where this process's compiled kernels are cached (the user's NUMBA_CACHE_DIR if set), or
    None where no folder is known (a read-only install)."""
    if _CACHE_FOLDER is None:
        folder = os.environ.get("NUMBA_CACHE_DIR")
        return Path(folder) if folder else None
    return _CACHE_FOLDER


def _use_the_source_cache_folder(numba) -> None:
    """Point Numba's cache at this source version's folder and remove older versions' folders
    (not where the user's NUMBA_CACHE_DIR or a read-only install leaves Numba's own)."""
    if _CACHE_FOLDER is None:
        return
    numba.config.CACHE_DIR = str(_CACHE_FOLDER)
    for old in _CACHE_FOLDER.parent.glob("numba-*"):
        if old != _CACHE_FOLDER:
            shutil.rmtree(old, ignore_errors=True)


def _load_cached_kernels_without_the_compiler() -> None:
    """Let a disk-cache hit load its kernel without first loading the compiler's registries.

    Numba prepares its whole compiler (every typing and lowering registry: some 200 modules'
    implementations, 0.14 s of CPU) before each cache load, though a cached kernel needs only
    the runtime that allocates arrays. A hit now initialises that runtime alone; a miss
    compiles as before, and the compiler loads the registries itself. Written against Numba
    0.68's ``Cache.load_overload`` (the same body less ``target_context.refresh()``)."""
    from numba.core.caching import Cache
    from numba.core.runtime import rtsys

    if not all(hasattr(Cache, name) for name in ("_load_overload",
                                                  "_guard_against_spurious_io_errors")):
        return  # a Numba whose cache is built otherwise: its own loader stays

    def load_overload(self, sig, target_context):
        rtsys.initialize(target_context)
        with self._guard_against_spurious_io_errors():
            return self._load_overload(sig, target_context)

    Cache.load_overload = load_overload


_NUMBA = None                 # the numba module, once loaded and prepared
_PENDING_OVERLOADS = []       # (function, options, implementation) registered before that


def numba_module():
    """Numba, imported and prepared for flexarm on the first call: its cache keyed to the
    source, the cache loader above, the :class:`Kernel` type and every ``overload`` declared
    so far registered. Also Numba's ``numba_extensions`` entry point."""
    global _NUMBA
    if _NUMBA is None:
        import numba
        from numba.core.typing.typeof import typeof_impl
        from numba.extending import overload as numba_overload

        _use_the_source_cache_folder(numba)
        _load_cached_kernels_without_the_compiler()
        typeof_impl.register(Kernel)(lambda kernel, context: typeof_impl(kernel.dispatcher,
                                                                         context))
        _NUMBA = numba
        while _PENDING_OVERLOADS:
            function, options, implementation = _PENDING_OVERLOADS.pop(0)
            numba_overload(function, **options)(implementation)
    return _NUMBA


def __getattr__(name: str):
    """``jit.types``: Numba's type classes, for the bodies of ``overload`` implementations
    (which run while Numba compiles, so Numba is loaded by then)."""
    if name == "types":
        return numba_module().types
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")


class Kernel:
    """A function compiled by Numba on first use: calling it, compiling a caller that uses it,
    or reading a dispatcher attribute (``signatures``, ``overloads``, ...) imports Numba and
    makes the dispatcher ``numba.njit(**options)(py_func)``. A ``native`` kernel called from
    Python runs its native library where one is built (:mod:`flexarm.native`)."""

    def __init__(self, py_func, options: dict, native: bool = False):
        self.py_func = py_func
        self.options = options
        self.native = native
        self._dispatcher = None
        self.__name__ = py_func.__name__
        self.__qualname__ = py_func.__qualname__
        self.__module__ = py_func.__module__
        self.__doc__ = py_func.__doc__
        self.__wrapped__ = py_func

    @property
    def dispatcher(self):
        """The Numba dispatcher (made on the first call)."""
        if self._dispatcher is None:
            self._dispatcher = numba_module().njit(**self.options)(self.py_func)
        return self._dispatcher

    def __call__(self, *args):
        if self.native:
            from flexarm.native import MISSING, call

            result = call(self, args)
            if result is not MISSING:
                return result
        return self.dispatcher(*args)

    def __getattr__(self, name: str):
        if name.startswith("__"):
            raise AttributeError(name)
        return getattr(self.dispatcher, name)

    def __repr__(self) -> str:
        return f"<flexarm kernel {self.__module__}.{self.__qualname__}>"

    def __reduce__(self):
        return named, (self.__module__, self.__qualname__)


def named(module: str, qualname: str):
    """The object ``qualname`` of ``module`` (how a pickled kernel, or a kernel and its argument
    types named in a native library's key, are found again)."""
    import importlib

    return getattr(importlib.import_module(module), qualname)


def njit(function=None, native: bool = False, **options):
    """``numba.njit`` deferred to first use (see :class:`Kernel`); the same options, and
    ``native=True`` for an entry point that Python calls (built as a native library)."""
    if function is not None:
        return Kernel(function, options, native)
    return lambda py_func: Kernel(py_func, options, native)


def overload(function, **options):
    """``numba.extending.overload``, registered when Numba is loaded."""
    def register(implementation):
        if _NUMBA is None:
            _PENDING_OVERLOADS.append((function, options, implementation))
        else:
            from numba.extending import overload as numba_overload
            numba_overload(function, **options)(implementation)
        return implementation
    return register


def _register_with_numba() -> None:
    """Numba's ``numba_extensions`` entry point: prepare Numba for flexarm's kernels before it
    compiles anything (code that imports Numba itself and calls a flexarm kernel)."""
    numba_module()


def has_disk_cache() -> bool:
    """Whether compiled kernels go to a known cache folder (so that :func:`is_compiled` can tell
    and another process can fill it)."""
    return cache_folder() is not None


def njit_borrowing(native: bool = False, **options):
    """``njit`` without Numba's reference counting (its NRT), for a function that allocates
    nothing and keeps none of the arrays it is given, such as the closed loop's right-hand side.

    Numba counts references to every array a variable holds, with an atomic add and subtract,
    and a body that reads some forty arrays from nested named tuples pays over a microsecond
    per call for them (benchmarks/bench_cpu_time.py). Compiled this way the body borrows the
    caller's arrays; an allocation inside it fails to compile, loudly. The functions it calls
    are compiled for it the same way (Numba hands its flags on), so they must not allocate
    either."""
    return njit(native=native, _nrt=False, **options)


def is_compiled(module: str, function: str) -> bool:
    """Whether the disk cache already holds ``function`` of ``module`` (e.g. 'closed_loop',
    'integrate_arm'): False on a fresh install, where the first call compiles it."""
    folder = cache_folder()
    return folder is not None and any(folder.glob(f"*/{module}.{function}-*.nbi"))
