"""Compiled kernels as native shared libraries, called without loading Numba.

A process that loads a kernel from Numba's disk cache still imports Numba and LLVM (about 0.3 s
of CPU), longer than a 10 s simulation takes. So each kernel declared ``njit(native=True)``
(the entry points that Python calls: the closed-loop integrators, the post-processing) is also
built, once per source version and argument structure, into a shared library of its own: a
Numba ``cfunc`` that rebuilds the arguments from flat buffers and calls the kernel, emitted as
position-independent object code and linked by the system's C compiler. A later process calls
it through ``ctypes``: the results are those of the Numba dispatcher, bit for bit (the same
optimised code), and Numba is not imported at all.

Where the library is built
    ``<Numba cache folder>/native-<source hash>-<processor hash>``
    (:func:`flexarm.jit.cache_folder`: an edit of the source starts afresh, and the build
    removes older versions' folders). A call that finds no library for its kernel and argument
    structure runs through Numba and is remembered; as the process ends, a process of its own
    builds what it remembered (:func:`build_aside`); ``flexarm warmup`` builds at once.
What is built
    Kernels whose arguments are C-contiguous arrays (float64, int64, int32, bool, complex128),
    Python scalars, None, and tuples or named tuples of these, and whose result is None or a
    scalar or a tuple of scalars. The compiled code may call the C library and ``libm`` only:
    Numba's error path is linked to stubs that keep the exception a kernel raises (Numba's
    pickle of its class and arguments), which Python then raises, as Numba would, with the
    kernel's arrays as it left them; an exception that cannot be rebuilt so (one whose
    message Numba formats at run time) has the call run again through Numba, from the arrays
    as the library left them. Arrays a kernel
    allocates come from a small runtime of Numba's layout linked in (``native_build``).
Switched off
    with ``FLEXARM_NATIVE=0`` (every call then goes through Numba), and where no C compiler
    (``cc``) is found or no cache folder can be written.
"""

from __future__ import annotations

import ctypes
from array import array
import os
import sys
from pathlib import Path

__all__ = ["call", "MISSING", "native_folder", "build", "build_aside", "build_recorded", "entries",
           "c_compiler", "wait_for_builds"]

MISSING = object()                 # what :func:`call` returns where no library serves a call
_DTYPES = ("<f8", "<i8", "<i4", "|b1", "<c16")   # float64, int64, int32, bool, complex128
_MANIFEST = "manifest.txt"         # one line per library: key repr, file, symbol, result kinds
_WANTED = "wanted.txt"             # keys run through Numba and not built yet, one repr a line
_UNBUILDABLE = "-"                 # the manifest's file for a key that cannot be built
# scalar types by name (Numba types NumPy's float64, int64 and bool_ as the Python scalars)
_SCALARS = {"float": ("f",), "float64": ("f",), "int": ("i",), "int64": ("i",),
            "bool": ("b",), "bool_": ("b",)}


def native_folder() -> Path | None:
    """Where the libraries of this source version and this kind of processor live
    (``native-<source hash>-<processor hash>`` in the Numba cache folder: the code is compiled
    for the processor's instruction set), or None where native kernels are off."""
    from flexarm.jit import SOURCE_HASH, cache_folder

    folder = cache_folder()
    if os.environ.get("FLEXARM_NATIVE", "1") == "0" or folder is None:
        return None
    if not _PROCESSOR:
        _PROCESSOR.append(_processor_hash())
    return folder / f"native-{SOURCE_HASH}-{_PROCESSOR[0]}"


_PROCESSOR: list = []              # the processor's hash, once computed


def _processor_hash() -> str:
    """A hash of the processor's architecture and instruction-set flags (Linux's cpuinfo)."""
    described = os.uname().machine if hasattr(os, "uname") else sys.platform
    try:
        with open("/proc/cpuinfo") as info:
            described += next((line for line in info if line.startswith(("flags", "Features"))),
                              "")
    except OSError:
        pass
    from flexarm.jit import short_hash

    return short_hash(described)


# ---- describing and flattening a call's arguments (no NumPy, no Numba) -------------------------

def describe(value, leaves=None):
    """The structure of one argument: a nested tuple of leaf kinds, or None where not supported;
    with ``leaves`` (four lists), also appends its array addresses, array sizes, floats and ints
    to them, in the order of the structure (the order the library's entry reads them in).

    ('a', dtype, ndim) a C-contiguous array, ('r', dtype, ndim) a read-only one; ('b',) bool;
    ('i',) int; ('f',) float; ('n',) None; ('t', 'module:Class', fields) a named tuple; ('u',
    items) a tuple."""
    kind = type(value)
    scalar = _SCALARS.get(kind.__name__)
    if scalar is not None:
        if leaves is not None and scalar == ("f",):
            leaves[2].append(float(value))
        elif leaves is not None:
            leaves[3].append(int(value))
        return scalar
    if value is None:
        return ("n",)
    if isinstance(value, tuple):
        items = tuple(describe(item, leaves) for item in value)
        if None in items or (kind is not tuple and not hasattr(kind, "_fields")):
            return None
        if kind is tuple:
            return ("u", items)
        return ("t", f"{kind.__module__}:{kind.__qualname__}", items)
    interface = getattr(value, "__array_interface__", None)
    if interface is None:
        return None
    flags = value.flags
    if interface["typestr"] not in _DTYPES or not flags.c_contiguous or value.ndim == 0:
        return None
    if leaves is not None:
        leaves[0].append(interface["data"][0])
        leaves[1].extend(interface["shape"])
    return ("a" if flags.writeable else "r", interface["typestr"], value.ndim)


# ---- calling a built library --------------------------------------------------------------------

class _Library:
    """One built kernel: its ctypes function, the kinds of its result, the error flag."""

    def __init__(self, path: Path, symbol: str, result: str):
        library = ctypes.CDLL(str(path))
        self.function = library[symbol]
        self.function.restype = None
        self.function.argtypes = [ctypes.c_void_p] * 6
        self.failed = ctypes.c_int.in_dll(library, "flexarm_native_failed")
        self.exception = (ctypes.c_char * 4096).in_dll(library, "flexarm_native_exception")
        self.exception_size = ctypes.c_int.in_dll(library, "flexarm_native_exception_size")
        self.result = result

    def __call__(self, addresses, shapes, floats, ints):
        float_out = (ctypes.c_double * 8)()
        int_out = (ctypes.c_int64 * 8)()
        buffers = [array("q", addresses), array("q", shapes), array("d", floats),
                   array("q", ints)]
        self.function(*[buffer.buffer_info()[0] if buffer else None for buffer in buffers],
                      float_out, int_out)
        if self.failed.value:
            self.failed.value = 0
            _raise_the_kernels_exception(self.exception.raw[:self.exception_size.value])
            return MISSING
        return _result(self.result, float_out, int_out)


def _raise_the_kernels_exception(pickled: bytes) -> None:
    """Raise the exception the kernel raised, from Numba's pickle of (class, arguments,
    location); return where there is none to rebuild (the caller then runs Numba)."""
    import pickle

    try:
        kind, arguments = pickle.loads(pickled)[:2] if pickled else (None, ())
    except Exception:          # a pickle this code cannot read: Numba raises it instead
        return
    if isinstance(kind, type) and issubclass(kind, BaseException):
        raise kind(*arguments)


def _result(kinds: str, float_out, int_out):
    """The kernel's result from the output buffers: ``kinds`` is '' (None), one letter (a
    scalar) or '(' and letters (a tuple); f float, i int, b bool."""
    values, f, i = [], 0, 0
    for kind in kinds.lstrip("("):
        if kind == "f":
            values.append(float_out[f])
            f += 1
        else:
            values.append(bool(int_out[i]) if kind == "b" else int_out[i])
            i += 1
    if kinds.startswith("("):
        return tuple(values)
    return values[0] if values else None


_LOADED: dict = {}                 # key repr -> _Library, or None where none is built
_MANIFEST_READ: list = []          # the manifest's entries once read: {key repr: (file, symbol, result)}
_RAN_THROUGH_NUMBA: set = set()    # key reprs called here without a library


def entries() -> dict:
    """The built libraries of this source version: {key repr: (file, symbol, result kinds)}."""
    if not _MANIFEST_READ:
        found = {}
        folder = native_folder()
        if folder is not None and (folder / _MANIFEST).exists():
            for line in (folder / _MANIFEST).read_text().splitlines():
                key, file, symbol, result = line.split("\t")
                found[key] = (file, symbol, result)
        _MANIFEST_READ.append(found)
    return _MANIFEST_READ[0]


def call(kernel, args):
    """``kernel(*args)`` through its built library (raising what the kernel raised), or
    :data:`MISSING` where none serves these arguments (then remembered for the next build)."""
    prepared = [_prepared(arg) for arg in args]
    if any(shape is None for shape, _ in prepared):
        return MISSING
    key = _key(kernel, tuple(shape for shape, _ in prepared))
    library = _LOADED.get(key, MISSING)
    if library is MISSING:
        library = _load(key)
        _LOADED[key] = library
    if library is None:
        if key not in entries():            # not tried yet (else: found unbuildable)
            _remember(key)
        return MISSING
    addresses, sizes, floats, ints = ([] for _ in range(4))
    for _, leaves in prepared:
        for flat, part in zip((addresses, sizes, floats, ints), leaves):
            flat.extend(part)
    return library(addresses, sizes, floats, ints)


_PREPARED: dict = {}   # id of a tuple argument -> (the tuple, its structure, its leaves)
_KEYS: dict = {}       # (kernel, structures) -> the manifest's key


def _prepared(value):
    """(structure, leaves) of one argument (see :func:`describe`). A tuple's are kept, with the
    tuple (the closed loop passes the same LoopArgs and workspace to each of its segments; a
    tuple cannot change)."""
    if not isinstance(value, tuple):
        leaves = ([], [], [], [])
        return describe(value, leaves), leaves
    kept = _PREPARED.get(id(value))
    if kept is None or kept[0] is not value:
        leaves = ([], [], [], [])
        if len(_PREPARED) >= 64:
            _PREPARED.clear()
        kept = _PREPARED[id(value)] = value, describe(value, leaves), leaves
    return kept[1], kept[2]


def _key(kernel, shapes) -> str:
    """The manifest's key of a call: the repr of (module, kernel, structures)."""
    key = _KEYS.get((kernel, shapes))
    if key is None:
        key = _KEYS[kernel, shapes] = repr((kernel.__module__, kernel.__qualname__, shapes))
    return key


def _remember(key: str) -> None:
    """Remember a key to build when the process ends."""
    if not _RAN_THROUGH_NUMBA:
        import atexit

        atexit.register(build_aside)
    _RAN_THROUGH_NUMBA.add(key)


def _load(key: str):
    entry = entries().get(key)
    if entry is None or entry[0] == _UNBUILDABLE:
        return None
    file, symbol, result = entry
    try:
        return _Library(native_folder() / file, symbol, result)
    except OSError:               # removed or unreadable meanwhile: Numba serves the call
        return None


def build_aside() -> None:
    """Start a process that builds the libraries this process ran without (registered to run
    as the process ends; the build runs on after it, its output discarded)."""
    folder = native_folder()
    if not _RAN_THROUGH_NUMBA or folder is None or not c_compiler():
        return
    import subprocess

    try:
        _hand_over(folder, _RAN_THROUGH_NUMBA)
        subprocess.Popen([sys.executable, "-m", "flexarm.native"], stdin=subprocess.DEVNULL,
                         stdout=subprocess.DEVNULL, stderr=subprocess.DEVNULL,
                         start_new_session=True)
    except OSError:
        return                     # a full disk or no process to spare: Numba serves next time
    _RAN_THROUGH_NUMBA.clear()


def _hand_over(folder: Path, keys) -> None:
    """Add ``keys`` to those waiting for a builder."""
    folder.mkdir(parents=True, exist_ok=True)
    with open(folder / _WANTED, "a") as wanted:
        wanted.write("".join(f"{key}\n" for key in sorted(keys)))


def c_compiler() -> str | None:
    """The system C compiler ($CC, else cc, gcc or clang), or None where there is none."""
    import shutil

    for candidate in (os.environ.get("CC"), "cc", "gcc", "clang"):
        if candidate and shutil.which(candidate):
            return candidate
    return None


# ---- building (loads Numba) ---------------------------------------------------------------------

def build_recorded() -> int:
    """Build, now, the libraries this process ran without (``flexarm warmup``, tests); the
    number built here (where another builder runs, it is handed the keys and waited for)."""
    keys = set(_RAN_THROUGH_NUMBA)
    _RAN_THROUGH_NUMBA.clear()
    built = build(keys)
    if built is None:
        _hand_over(native_folder(), keys)
        wait_for_builds()
        _forget_what_was_read()
    return built or 0


def build(keys=None) -> int | None:
    """Build a library for each key repr in ``keys`` that has none yet (None: those waiting in
    ``wanted.txt``, until none waits); the number built, or None where another builder holds
    the lock. Keys whose kernel cannot be built natively are marked unbuildable. The manifest
    is rewritten atomically after each batch."""
    folder = native_folder()
    if folder is None or not c_compiler():
        return 0
    folder.mkdir(parents=True, exist_ok=True)
    _remove_older_versions(folder)
    with _BuildLock(folder) as locked:
        if not locked:
            return None
        built = 0 if keys is None else _build_batch(folder, keys)
        while keys is None and (folder / _WANTED).exists():
            built += _build_batch(folder, _take_wanted(folder))
    return built


def _take_wanted(folder: Path) -> set:
    """The keys waiting, moved aside first (keys a process adds meanwhile start a new file)."""
    taken = folder / f"{_WANTED}.taken"
    os.replace(folder / _WANTED, taken)
    keys = set(taken.read_text().splitlines())
    taken.unlink()
    return keys


def _build_batch(folder: Path, keys) -> int:
    """Build the keys not in the manifest yet and rewrite it; the number built."""
    _forget_what_was_read()
    known = dict(entries())
    built = 0
    for key in sorted(set(keys) - set(known)):
        known[key] = _build_one(folder, key)
        built += known[key][0] != _UNBUILDABLE
    _write_manifest(folder, known)
    _forget_what_was_read()
    return built


def _forget_what_was_read() -> None:
    """Read the manifest and load the libraries afresh on the next call."""
    _MANIFEST_READ.clear()
    _LOADED.clear()


def _remove_older_versions(folder: Path) -> None:
    """Remove the folders of other source versions (those of other processors stay)."""
    import shutil

    for old in folder.parent.glob("native-*"):
        if old != folder and old.name.rsplit("-", 1)[-1] == folder.name.rsplit("-", 1)[-1]:
            shutil.rmtree(old, ignore_errors=True)


class _BuildLock:
    """An exclusive lock file in the folder (one taken more than 10 minutes ago is stale)."""

    def __init__(self, folder: Path):
        self.path = folder / "build.lock"
        self.held = False

    def __enter__(self) -> bool:
        import time

        try:
            if self.path.exists() and time.time() - self.path.stat().st_mtime > 600:
                self.path.unlink(missing_ok=True)
            os.close(os.open(self.path, os.O_CREAT | os.O_EXCL | os.O_WRONLY))
            self.held = True
        except OSError:
            self.held = False
        return self.held

    def __exit__(self, *exc) -> None:
        if self.held:
            self.path.unlink(missing_ok=True)


def _write_manifest(folder: Path, known: dict) -> None:
    from flexarm.files import atomic_write

    text = "".join(f"{key}\t{file}\t{symbol}\t{result}\n"
                   for key, (file, symbol, result) in sorted(known.items()))
    atomic_write(folder / _MANIFEST, lambda tmp: Path(tmp).write_text(text), "native manifest")


def _build_one(folder: Path, key: str):
    """Compile, emit and link one kernel's library: (file, symbol, result kinds), with the file
    :data:`_UNBUILDABLE` where the kernel cannot be built natively (not tried again)."""
    import ast

    import hashlib

    from flexarm.native_build import build_library

    name = "k" + hashlib.sha1(key.encode()).hexdigest()[:20] + ".so"
    try:
        module, qualname, shapes = ast.literal_eval(key)
        built = build_library(module, qualname, shapes, folder / name, c_compiler())
    except Exception:   # a kernel gone, a key garbled, Numba's typing or the link refused:
        built = None    # that key runs through Numba; the other keys are still built
    if built is None:
        return _UNBUILDABLE, "", ""
    symbol, result = built
    return name, symbol, result


def wait_for_builds(limit_s: float = 300.0) -> bool:
    """Wait until no build runs or waits here (the builder a process started as it ended has
    finished); whether that happened within ``limit_s`` (benchmarks, tests)."""
    import time

    folder = native_folder()
    deadline = time.monotonic() + limit_s
    while folder is not None and ((folder / "build.lock").exists()
                                  or (folder / _WANTED).exists()):
        if time.monotonic() > deadline:
            return False
        time.sleep(0.2)
    return True


if __name__ == "__main__":
    build()
