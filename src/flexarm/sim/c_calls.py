"""Calls of a C function by its address from compiled code: the generated engine's
``fa_forward_dynamics`` and ``fa_control_law`` (:mod:`flexarm.codegen.c_target`) inside the
closed loop.

The address is an ordinary integer argument (:class:`flexarm.sim.closed_loop.GeneratedDynamics`,
:class:`~flexarm.sim.closed_loop.GeneratedLaw`), so the loop that calls it is one compiled
function for every arm, cached like the engine's, and can be built as a native library
(:mod:`flexarm.native`): a run on the generated engine then loads neither Numba nor LLVM.
Imported only while Numba compiles (by the closed loop's overloads), since it imports Numba.
"""

from __future__ import annotations

import ctypes

from llvmlite import ir
from numba import types
from numba.core.errors import TypingError
from numba.extending import intrinsic

__all__ = ["call_forward_dynamics", "call_control_law"]

_NUMBA_TYPES = {ctypes.c_void_p: types.uintp, ctypes.c_int: types.int32,
                ctypes.c_double: types.float64}
"""The Numba type each C argument must have: an array's address (``x.ctypes.data``), an int32,
a float64."""


def _signature(result, function: str, address, arguments):
    """``result(address, *arguments)``, checked against fa_<function>'s C prototype
    (:func:`flexarm.codegen.c_target.argument_types`): TypingError for another arity or type,
    which the C function would read as garbage."""
    from flexarm.codegen.c_target import argument_types

    expected = tuple(_NUMBA_TYPES[kind] for kind in argument_types(function))
    if not isinstance(address, types.Integer) or tuple(arguments) != expected:
        raise TypingError(f"fa_{function}: expected an integer address and the arguments "
                          f"{expected}, got {address} and {tuple(arguments)}")
    return result(address, *arguments)


def _call(context, builder, signature, args, result: ir.Type):
    """``(*address)(args...)``: the addresses of arrays (``uintp``) are passed as ``void *``,
    the int32 and float64 arguments as C ``int`` and ``double``."""
    void_p = ir.IntType(8).as_pointer()
    kinds = [void_p if t == types.uintp else context.get_value_type(t) for t in signature.args[1:]]
    values = [builder.inttoptr(v, void_p) if kind == void_p else v
              for kind, v in zip(kinds, args[1:])]
    function = builder.inttoptr(args[0], ir.FunctionType(result, kinds).as_pointer())
    return builder.call(function, values)


@intrinsic
def call_forward_dynamics(typingctx, address, q, v, tau, acc):
    """``int fa_forward_dynamics(q, v, tau, acc)`` at ``address`` (the arrays as
    ``x.ctypes.data``); returns its status (int32)."""
    def codegen(context, builder, signature, args):
        return _call(context, builder, signature, args, ir.IntType(32))
    return _signature(types.int32, "forward_dynamics", address, (q, v, tau, acc)), codegen


@intrinsic
def call_control_law(typingctx, address, q, v, theta_d, rate_d, accel_d, feedback,
                     inverse_dynamics, gravity_compensation, mu, Kp, Kd, tau):
    """``void fa_control_law(...)`` at ``address`` (flexarm_model.h; arrays as
    ``x.ctypes.data``, the three flags int32, mu a float64)."""
    def codegen(context, builder, signature, args):
        _call(context, builder, signature, args, ir.VoidType())
        return context.get_dummy_value()
    arguments = (q, v, theta_d, rate_d, accel_d, feedback, inverse_dynamics,
                 gravity_compensation, mu, Kp, Kd, tau)
    return _signature(types.void, "control_law", address, arguments), codegen
