"""The one door to Numba: ``from flexarm.jit import njit`` (and ``overload``, ``types`` for a
function whose compiled body depends on an argument's type; ``njit_borrowing`` for a hot function
that only reads and writes the arrays it is given).

Importing this module keys Numba's disk cache to the package's source before any kernel is
decorated (a cached kernel inlines the functions it calls from other files, so any edit must
recompile everything once). Only the compiled wings (engine, sim, linear) import it, so commands
that need no kernel (``flexarm check``) never load Numba.
"""

from __future__ import annotations

import numba
from numba import njit, types
from numba.extending import overload

__all__ = ["njit", "njit_borrowing", "overload", "types", "is_compiled", "has_disk_cache"]


def _key_numba_cache_to_the_source() -> None:
    """Point Numba's disk cache at a folder named by a hash of the whole package's source.

    Numba stamps a cached function with its own file only, but it compiles the functions it
    calls (in other files) into it: after an edit to ``radau.py`` alone, ``simulate.py``'s
    cached loop would still run the old Radau code. One folder per source version makes any
    edit recompile everything once; older folders are removed. A user's own NUMBA_CACHE_DIR
    wins."""
    import hashlib
    import os
    import shutil
    from pathlib import Path

    if os.environ.get("NUMBA_CACHE_DIR"):
        return
    root = Path(__file__).resolve().parent
    digest = hashlib.sha1()
    for path in sorted(root.rglob("*.py")):
        digest.update(path.relative_to(root).as_posix().encode() + path.read_bytes())
    caches = root / "__pycache__"
    current = caches / f"numba-{digest.hexdigest()[:16]}"
    try:
        current.mkdir(parents=True, exist_ok=True)
    except OSError:
        return  # a read-only install: Numba's own fallback locations apply
    numba.config.CACHE_DIR = str(current)
    for old in caches.glob("numba-*"):
        if old != current:
            shutil.rmtree(old, ignore_errors=True)



_key_numba_cache_to_the_source()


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


_load_cached_kernels_without_the_compiler()


def has_disk_cache() -> bool:
    """Whether compiled kernels go to a known cache folder (so that :func:`is_compiled` can tell
    and another process can fill it)."""
    return bool(numba.config.CACHE_DIR)


def njit_borrowing(**options):
    """``njit`` without Numba's reference counting (its NRT), for a function that allocates
    nothing and keeps none of the arrays it is given, such as the closed loop's right-hand side.

    Numba counts references to every array a variable holds, with an atomic add and subtract,
    and a body that reads some forty arrays from nested named tuples pays over a microsecond
    per call for them (benchmarks/bench_cpu_time.py). Compiled this way the body borrows the
    caller's arrays; an allocation inside it fails to compile, loudly. The functions it calls
    are compiled as they are declared."""
    return njit(_nrt=False, **options)


def is_compiled(module: str, function: str) -> bool:
    """Whether the disk cache already holds ``function`` of ``module`` (e.g. 'closed_loop',
    'integrate_arm'): False on a fresh install, where the first call compiles it."""
    from pathlib import Path

    folder = numba.config.CACHE_DIR
    return bool(folder) and any(Path(folder).glob(f"*/{module}.{function}-*.nbi"))
