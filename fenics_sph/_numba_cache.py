"""Make Numba's on-disk cache work for kernels that take other jitted functions as arguments."""

from __future__ import annotations

import hashlib
from typing import Any

import numba
import numpy as np
import numpy.typing as npt
from llvmlite import ir
from numba.core import cgutils
from numba.experimental import function_type
from numba.extending import intrinsic

__all__ = [
    "FASTMATH",
    "function_address",
    "function_from_address",
    "jit_on_first_call",
    "pin_dispatcher_uuid",
]

#: The one fast-math flag set of every FE and SPH kernel: LLVM may reassociate, contract into
#: FMAs, use reciprocals and ignore the sign of zero, but not assume that no value is NaN or
#: infinite (``nnan``/``ninf``): the FE kernels must see NaN volumes, and the SPH state update
#: takes ``max(p, pc)`` with ``pc = -inf`` (no tension cutoff), undefined under ``ninf``.
FASTMATH = {"nsz", "arcp", "contract", "reassoc"}  # a set: Numba takes no frozenset


def pin_dispatcher_uuid(fn: Any) -> None:
    """Give a package kernel function a deterministic Numba identity, so caches can hit.

    A jitted function that takes another jitted function as an argument has that dispatcher in
    its cache key, and a dispatcher pickles with a random per-process UUID, so ``cache=True``
    never hits across processes (numba issues #6264, #2956): every run recompiled each pair loop
    (about 30 s of CPU for the test suite). We set the UUID, before Numba draws one, from the
    function's module, name and a hash of its bytecode and constants: an edit to the kernel
    changes the UUID and misses the cache instead of loading stale code (an edit confined to a
    helper it inlines, such as ``_cubic_c``, is not seen: Numba's usual rule that only the
    cached function's own file is checked; clear ``__pycache__`` then). Only functions of this
    package are pinned (a user's ``__main__.theta`` could reuse a name with other code). This
    touches Numba's private ``_MemoMixin`` state, so any failure just leaves the random UUID.
    """
    py = getattr(fn, "py_func", None)
    if py is None or not py.__module__.startswith("fenics_sph."):
        return
    try:
        if getattr(fn, "_MemoMixin__uuid", None) is not None:
            return
        code = py.__code__
        digest = hashlib.sha256(code.co_code + repr(code.co_consts).encode()).hexdigest()[:16]
        fn._set_uuid(f"{py.__module__}.{py.__qualname__}:{digest}")
    except (AttributeError, AssertionError):
        return


def function_address(fn: Any, signature: Any) -> npt.NDArray[np.int64]:
    """The machine addresses of a jitted function, for :func:`function_from_address`.

    A kernel that takes a first-class ``FunctionType`` argument pays its unboxing at every call:
    Numba types the dispatcher, unpickles the signature twice and looks the compiled function
    up in Python, about 40 us per function (78 us for a strength update and an EOS, measured
    beside 0.8 us for a kernel of arrays only; a step of a 4000-cell brick part is 0.8 ms). A
    part resolves the addresses once instead and passes them as integers.

    Args:
        fn: a jitted function (dispatcher) or ``cfunc`` compiled, or compilable, for
            ``signature``; it must stay alive as long as the addresses are used.
        signature: the Numba signature of the first-class function type.

    Returns:
        (2,) int64: the C-ABI wrapper address and the Numba-ABI entry point (0 for a cfunc:
        calls then go through the wrapper).
    """
    c_addr = function_type._get_wrapper_address(fn, signature)
    jit_addr = function_type._get_jit_address(fn, signature)
    return np.array([c_addr, jit_addr], dtype=np.int64)


def function_from_address(signature: Any) -> Any:
    """An intrinsic ``as_function(c_addr, jit_addr)`` giving a ``FunctionType(signature)`` value.

    Inside jitted code the value is called like the function whose addresses
    :func:`function_address` gave (through the Numba-ABI entry point when it is not 0, as Numba
    calls a dispatcher passed as a first-class function), without the per-call unboxing.
    """
    fn_type = numba.types.FunctionType(signature)

    @intrinsic
    def as_function(typingctx: Any, c_addr: Any, jit_addr: Any) -> Any:
        del typingctx, c_addr, jit_addr

        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
            voidptr = context.get_value_type(numba.types.voidptr)
            value = cgutils.create_struct_proxy(fn_type)(context, builder)
            value.c_addr = builder.inttoptr(args[0], voidptr)
            value.py_addr = ir.Constant(voidptr, None)  # no Python object behind it
            value.jit_addr = builder.inttoptr(args[1], voidptr)
            return value._getvalue()

        return fn_type(numba.types.int64, numba.types.int64), codegen

    return as_function


class _FirstCallKernel:
    """A kernel compiled for one signature at its first call (see :func:`jit_on_first_call`)."""

    def __init__(self, py_func: Any, signature: Any, options: dict[str, Any]) -> None:
        self.py_func = py_func
        self.signature = signature
        self._options = options
        self._dispatcher: Any = None
        self.__doc__ = py_func.__doc__
        self.__name__ = py_func.__name__
        self.__qualname__ = py_func.__qualname__
        self.__module__ = py_func.__module__
        self.__wrapped__ = py_func

    @property
    def dispatcher(self) -> Any:
        """The Numba dispatcher, compiled (or loaded from the cache) on first access."""
        if self._dispatcher is None:
            self._dispatcher = numba.njit(self.signature, **self._options)(self.py_func)
        return self._dispatcher

    def __call__(self, *args: Any) -> Any:
        return self.dispatcher(*args)


def jit_on_first_call(signature: Any, **options: Any) -> Any:
    """``numba.njit(signature, **options)``, but compiled at the first call, not at import.

    A fixed signature makes a kernel that takes jitted functions compile once: with the
    strength update and EOS typed as first-class ``FunctionType`` s instead of dispatchers,
    every material shares one machine code (typed by dispatcher, each material compiled the
    whole fused kernel again). An eager ``njit(signature)`` would compile at import, so a
    brick-only run would wait for the shell kernel; this defers it to the first use.
    """

    def wrap(py_func: Any) -> _FirstCallKernel:
        return _FirstCallKernel(py_func, signature, options)

    return wrap
