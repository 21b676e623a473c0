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

from llvmlite import ir
from numba import types
from numba.extending import intrinsic

__all__ = ["call_forward_dynamics", "call_control_law"]


def _call(context, builder, signature, args, result: ir.Type):
    """``(*address)(args...)``: integers of pointer size (``array.ctypes.data``) are passed as
    ``void *``, every other argument as its own C type."""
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
    return types.int32(address, q, v, tau, acc), codegen


@intrinsic
def call_control_law(typingctx, address, q, v, theta_d, rate_d, accel_d, feedback,
                     inverse_dynamics, gravity_compensation, mu, Kp, Kd, tau):
    """``void fa_control_law(...)`` at ``address`` (flexarm_model.h; arrays as
    ``x.ctypes.data``, the three flags int32, mu a double)."""
    def codegen(context, builder, signature, args):
        _call(context, builder, signature, args, ir.VoidType())
        return context.get_dummy_value()
    return types.void(address, q, v, theta_d, rate_d, accel_d, feedback, inverse_dynamics,
                      gravity_compensation, mu, Kp, Kd, tau), codegen
