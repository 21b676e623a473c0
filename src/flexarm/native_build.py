"""Building one native kernel library for :mod:`flexarm.native` (this module loads Numba).

The library holds a Numba ``cfunc`` with one C signature for every kernel::

    void entry(int64 *addresses, int64 *shapes, double *floats, int64 *ints,
               double *float_out, int64 *int_out)

whose body rebuilds the kernel's arguments (arrays over the addresses and shapes, scalars,
tuples and named tuples of these, in the order of :func:`flexarm.native.describe`), calls the
kernel and writes its scalar results to the output buffers. Numba compiles it against the
kernel's own compiled code (from the disk cache where it is there); LLVM emits the linked module
as position-independent object code; the C compiler links it with stubs for Numba's error path
into ``target``, with the little of Numba's runtime that kernels use (allocation, reshaping).
"""

from __future__ import annotations

import os
import subprocess
import tempfile
from pathlib import Path

import numpy as np

from flexarm.jit import named, numba_module

__all__ = ["build_library"]

_ERROR_PATH_PREFIXES = ("Py", "_Py", "numba_", "NRT_")   # symbols of Numba's and Python's
_ERROR_PATH = {"numba_gil_ensure", "numba_gil_release", "numba_do_raise",
               "numba_runtime_build_excinfo_struct", "numba_fatal_error"}

_PYTHON_ERROR_API = ("PyErr_", "PyExc_")
_PYTHON_OBJECTS = {"PyUnicode_FromString", "PyBytes_FromStringAndSize", "Py_DecRef",
                   "Py_IncRef"}
# The part of Numba's runtime a kernel may use: allocating and freeing arrays (a meminfo header
# of Numba's layout, then the aligned data, in one block), reshaping a contiguous array without
# copying (any other reshape reports failure, so that Numba serves the call), and keeping the
# pickled exception a kernel raises (flexarm.native raises it in Python).
_RUNTIME = """\
#include <stdint.h>
#include <stdlib.h>
#include <string.h>
typedef struct { size_t refct; void (*dtor)(void *, size_t, void *); void *dtor_info;
                 void *data; size_t size; void *external_allocator; } MemInfo;
int flexarm_native_failed = 0;
#define HIDDEN __attribute__((visibility("hidden")))

HIDDEN MemInfo *NRT_MemInfo_alloc_aligned(size_t size, unsigned align) {
    MemInfo *info = malloc(sizeof(MemInfo) + size + align);
    if (info == NULL) { flexarm_native_failed = 1; return NULL; }
    uintptr_t start = (uintptr_t)(info + 1), skip = align ? (align - start % align) % align : 0;
    info->refct = 1; info->dtor = NULL; info->dtor_info = NULL;
    info->data = (void *)(start + skip); info->size = size; info->external_allocator = NULL;
    return info;
}
HIDDEN void NRT_MemInfo_call_dtor(MemInfo *info) {
    if (info->dtor) info->dtor(info->data, info->size, info->dtor_info);
    free(info);
}
HIDDEN void NRT_Free(void *pointer) { free(pointer); }

/* 1 and the new strides where the array is contiguous in the order asked for, else 0 */
HIDDEN int numba_attempt_nocopy_reshape(intptr_t nd, const intptr_t *dims,
        const intptr_t *strides, intptr_t newnd, const intptr_t *newdims,
        intptr_t *newstrides, intptr_t itemsize, int is_f_order) {
    intptr_t expected = itemsize, size = 1, newsize = 1;
    for (intptr_t k = 0; k < nd; k++) {
        intptr_t axis = is_f_order ? k : nd - 1 - k;
        if (dims[axis] != 1 && strides[axis] != expected) return 0;
        expected *= dims[axis]; size *= dims[axis];
    }
    for (intptr_t k = 0; k < newnd; k++) newsize *= newdims[k];
    if (size == 0 || size != newsize) return 0;
    expected = itemsize;
    for (intptr_t k = 0; k < newnd; k++) {
        intptr_t axis = is_f_order ? k : newnd - 1 - k;
        newstrides[axis] = expected; expected *= newdims[axis];
    }
    return 1;
}

/* A raised exception: Numba's pickle of (class, arguments, location), kept for Python */
char flexarm_native_exception[4096];
int flexarm_native_exception_size = 0;
HIDDEN void *numba_unpickle(const char *data, int size, const char *hashed) {
    flexarm_native_failed = 1;
    if (size > 0 && (size_t)size <= sizeof flexarm_native_exception) {
        memcpy(flexarm_native_exception, data, size); flexarm_native_exception_size = size;
    }
    return NULL;   /* no object: the wrapper raises nothing itself */
}

/* The rest of Numba's error path, as stubs: each raises the flag */
#define FUNCTION(name) HIDDEN long long name(void) { flexarm_native_failed = 1; return 0; }
#define DATA(name) HIDDEN void *name = 0;
"""
_IMPLEMENTED = {"NRT_MemInfo_alloc_aligned", "NRT_MemInfo_call_dtor", "NRT_Free",
                "numba_attempt_nocopy_reshape", "numba_unpickle"}


def build_library(module: str, qualname: str, shapes: tuple, target: Path, compiler: str):
    """Build ``module.qualname``'s library for arguments of structure ``shapes`` into
    ``target``: (the entry's symbol, the result kinds), or None where it cannot be built."""
    numba = numba_module()
    kernel = named(module, qualname)
    argument_types = tuple(numba.typeof(_sample(shape)) for shape in shapes)
    kernel.dispatcher.compile(argument_types)
    return_type = kernel.dispatcher.overloads[argument_types].signature.return_type
    result = _result_kinds(numba.types, return_type)
    if result is None:
        return None
    entry = _entry_cfunc(numba, kernel, shapes, result)
    library = entry._library
    library._ensure_finalized()
    stubs = _stub_source(library._final_module)
    if stubs is None:
        return None
    _link(_object_code(library), stubs, target, compiler)
    return entry.native_name, result


def _sample(shape):
    """A value of structure ``shape`` (for Numba's typeof)."""
    kind = shape[0]
    if kind in "ar":
        array = np.zeros((1,) * shape[2], dtype=np.dtype(shape[1]))
        array.flags.writeable = kind == "a"
        return array
    if kind in "fib":
        return {"f": 0.0, "i": 0, "b": False}[kind]
    if kind == "n":
        return None
    items = [_sample(item) for item in shape[-1]]
    if kind == "u":
        return tuple(items)
    return named(*shape[1].split(":"))(*items)


def _result_kinds(types, return_type) -> str | None:
    """'' for None, 'f'/'i'/'b' for a scalar, '(' and letters for a tuple of scalars (at most
    eight of each kind), None for anything else."""
    def kind(t):
        if isinstance(t, types.Boolean):
            return "b"
        if isinstance(t, types.Integer):
            return "i"
        if isinstance(t, types.Float):
            return "f"
        return None

    if isinstance(return_type, types.NoneType):
        return ""
    if isinstance(return_type, types.BaseTuple):
        kinds = [kind(t) for t in return_type]
        if None in kinds or kinds.count("f") > 8 or len(kinds) - kinds.count("f") > 8:
            return None
        return "(" + "".join(kinds)
    return kind(return_type)


class _Source:
    """The wrapper's body: argument expressions over the flat buffers, and the names they use."""

    def __init__(self, numba):
        self.numba = numba
        self.names: dict = {"carray": numba.carray}
        self.counts = {"addresses": 0, "shapes": 0, "floats": 0, "ints": 0}

    def take(self, buffer: str, n: int = 1) -> list:
        start = self.counts[buffer]
        self.counts[buffer] += n
        return [f"{buffer}[{k}]" for k in range(start, start + n)]

    def expression(self, shape) -> str:
        kind = shape[0]
        if kind in "ar":
            pointer = self.name(f"_pointer_{shape[1][1:]}", lambda: _pointer_cast(
                self.numba, self.numba.from_dtype(np.dtype(shape[1]))))
            (address,) = self.take("addresses")
            sizes = ", ".join(self.take("shapes", shape[2]))
            array = f"carray({pointer}({address}), ({sizes},))"
            if kind == "r":
                array = f"{self.name('_readonly', lambda: _readonly_view(self.numba))}({array})"
            return array
        if kind == "f":
            return self.take("floats")[0]
        if kind == "i":
            return self.take("ints")[0]
        if kind == "b":
            return f"({self.take('ints')[0]} != 0)"
        if kind == "n":
            return "None"
        items = ", ".join(self.expression(item) for item in shape[-1])
        if kind == "u":
            return f"({items},)"
        cls = self.name(f"_class_{len(self.names)}", lambda: named(*shape[1].split(":")))
        return f"{cls}({items})"

    def name(self, name: str, make) -> str:
        if name not in self.names:
            self.names[name] = make()
        return name


def _pointer_cast(numba, dtype):
    """A compiled cast of an int64 address to a pointer to ``dtype``."""
    from numba.extending import intrinsic

    pointer_type = numba.types.CPointer(dtype)

    @intrinsic
    def as_pointer(typingctx, address):
        def codegen(context, builder, signature, args):
            return builder.inttoptr(args[0], context.get_value_type(pointer_type))
        return pointer_type(numba.types.int64), codegen

    return as_pointer


def _readonly_view(numba):
    """A compiled retyping of an array as read-only (the same data, Numba's type for the
    read-only arrays Python passes, so the kernel's compiled specialisation serves)."""
    from numba.extending import intrinsic

    @intrinsic
    def readonly(typingctx, array):
        def codegen(context, builder, signature, args):
            return args[0]
        return array.copy(readonly=True)(array), codegen

    return readonly


def _entry_cfunc(numba, kernel, shapes, result: str):
    """The kernel's C entry (a Numba cfunc) over the flat buffers."""
    source = _Source(numba)
    call = ", ".join(source.expression(shape) for shape in shapes)
    lines = ["def entry(addresses, shapes, floats, ints, float_out, int_out):",
             f"    result = kernel({call})"]
    values = ["result"] if not result.startswith("(") else \
        [f"result[{k}]" for k in range(len(result) - 1)]
    f = i = 0
    for value, kind in zip(values, result.lstrip("(")):
        if kind == "f":
            lines.append(f"    float_out[{f}] = {value}")
            f += 1
        else:
            lines.append(f"    int_out[{i}] = {value}")
            i += 1
    namespace = dict(source.names, kernel=kernel)
    exec("\n".join(lines), namespace)
    types = numba.types
    int_pointer, float_pointer = types.CPointer(types.int64), types.CPointer(types.float64)
    signature = types.void(int_pointer, int_pointer, float_pointer, int_pointer,
                           float_pointer, int_pointer)
    return numba.cfunc(signature, nopython=True)(namespace["entry"])


def _stub_source(module) -> str | None:
    """The C runtime above with stubs for the undefined symbols of Numba's error path, or None
    where the module needs other parts of Numba or Python."""
    lines = [_RUNTIME]
    for value, kind in [(f, "FUNCTION") for f in module.functions] + \
                       [(g, "DATA") for g in module.global_variables]:
        name = value.name
        if not value.is_declaration or name.startswith("llvm.") \
                or not name.startswith(_ERROR_PATH_PREFIXES) or name in _IMPLEMENTED:
            continue
        if not (name in _ERROR_PATH or name in _PYTHON_OBJECTS
                or name.startswith(_PYTHON_ERROR_API)):
            return None
        lines.append(f"{kind}({name})")
    return "\n".join(lines) + "\n"


def _object_code(library) -> bytes:
    """The library's linked module as position-independent object code for this CPU (the CPU
    and features Numba compiles for)."""
    import llvmlite.binding as ll

    codegen = library.codegen
    machine = ll.Target.from_default_triple().create_target_machine(
        cpu=codegen._get_host_cpu_name(), features=codegen._get_host_cpu_features(), opt=3,
        reloc="pic", codemodel="default")
    return machine.emit_object(library._final_module)


def _link(object_code: bytes, stubs: str, target: Path, compiler: str) -> None:
    """Link the object code and the stubs into the shared library ``target`` (atomically)."""
    with tempfile.TemporaryDirectory(dir=target.parent, prefix=".build-") as folder:
        objects = Path(folder) / "kernel.o"
        objects.write_bytes(object_code)
        (Path(folder) / "stubs.c").write_text(stubs)
        linked = Path(folder) / "kernel.so"
        subprocess.run([compiler, "-shared", "-fPIC", "-O1", "-o", str(linked), str(objects),
                        str(Path(folder) / "stubs.c"), "-Wl,--no-undefined", "-lm", "-lc"],
                       check=True, capture_output=True)
        os.replace(linked, target)
