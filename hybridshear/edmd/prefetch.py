"""Software prefetch for the Numba kernels: a hint to start loading a cache line now.

Numba has no prefetch of its own; :func:`prefetch` lowers to LLVM's ``llvm.prefetch`` (read,
high temporal locality, data cache).  It never faults and changes no value: it only lets the
loads of rows that an event will read soon (the partners of a colliding pair, the next levels
of the heap) overlap with the arithmetic before them instead of waiting one after another.
"""
from __future__ import annotations

from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic


@intrinsic
def prefetch(typingctx, arr, i, offset):
    """Prefetch the cache line holding byte ``offset`` of row ``i`` of ``arr`` (the element
    ``i`` of a 1-D array; row ``i`` of an n-D one, along its first axis).  No bounds check:
    the address is only a hint (an address outside the array is harmless)."""
    if not (isinstance(arr, types.Array) and isinstance(i, types.Integer)
            and isinstance(offset, types.Integer)):
        return None

    def codegen(context, builder, sig, args):
        aryty = sig.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        row = context.cast(builder, args[1], sig.args[1], types.intp)
        off = context.cast(builder, args[2], sig.args[2], types.intp)
        stride = cgutils.unpack_tuple(builder, ary.strides, aryty.ndim)[0]
        base = builder.ptrtoint(ary.data, cgutils.intp_t)
        addr = builder.add(builder.add(base, builder.mul(row, stride)), off)
        i8p = ir.IntType(8).as_pointer()
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [i8p, i32, i32, i32])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.prefetch.p0")
        # read (0), high temporal locality (3), data cache (1)
        builder.call(fn, [builder.inttoptr(addr, i8p), i32(0), i32(3), i32(1)])
        return context.get_dummy_value()

    return types.void(arr, i, offset), codegen
