"""A hint to the processor inside compiled loops: start fetching the cache line that
holds an element of a row, without waiting for it (LLVM's ``llvm.prefetch``, an x86
``prefetcht0``; a no-op where the target has none, and never a fault).

The scans of :mod:`core.vision.columns` read every few rows of a frame that has just
arrived from memory: the hardware's own prefetcher follows a row but not the jump to
the next sampled one, so each row started with a wait for memory. Fetching the rows two
samples ahead while the current one is compared hides that wait.
"""

from __future__ import annotations

from collections.abc import Callable
from typing import Any, cast

import numba
from llvmlite import ir
from numba import types
from numba.core import cgutils
from numba.extending import intrinsic

#: bytes of a cache line (x86-64, ARMv8: 64)
LINE_BYTES = 64


@intrinsic
def _prefetch(typingctx: Any, row: Any, index: Any) -> Any:
    """``prefetch(row, i)`` in an ``njit`` function: fetch the cache line of ``row[i]``
    (a 1-D array, any strides) for reading; returns nothing and changes nothing."""
    if not (isinstance(row, types.Array) and row.ndim == 1
            and isinstance(index, types.Integer)):
        return None
    sig = types.void(row, index)

    def codegen(context: Any, builder: Any, signature: Any, args: Any) -> Any:
        aryty = signature.args[0]
        ary = context.make_array(aryty)(context, builder, args[0])
        idx = context.cast(builder, args[1], signature.args[1], types.intp)
        ptr = cgutils.get_item_pointer(context, builder, aryty, ary, [idx],
                                       wraparound=False)
        i32 = ir.IntType(32)
        fnty = ir.FunctionType(ir.VoidType(), [ptr.type, i32, i32, i32])
        fn = cgutils.get_or_insert_function(builder.module, fnty, "llvm.prefetch.p0")
        # (read, locality 3: keep in every cache level, data cache)
        builder.call(fn, [ptr, ir.Constant(i32, 0), ir.Constant(i32, 3), ir.Constant(i32, 1)])
        return context.get_dummy_value()

    return sig, codegen


#: (typed as it is called from compiled code: the intrinsic's typing context is numba's)
prefetch = cast("Callable[[Any, int], None]", _prefetch)


@numba.njit(cache=True, nogil=True, inline="always")
def prefetch_row(row: Any) -> None:
    """Prefetch every cache line of ``row`` (a 1-D array, one element per
    :data:`LINE_BYTES`), in an ``njit`` function."""
    step = max(LINE_BYTES // row.itemsize, 1)
    for c in range(0, row.size, step):
        prefetch(row, c)
