"""Make Numba's on-disk cache work for kernels that take other jitted functions as arguments."""

from __future__ import annotations

import functools
import hashlib
import os
import types
from typing import Any

import numba
import numpy as np
import numpy.typing as npt
from llvmlite import ir
from numba.core import cgutils
from numba.core.dispatcher import Dispatcher as _Dispatcher
from numba.experimental import function_type
from numba.extending import intrinsic

__all__ = [
    "FASTMATH",
    "KERNEL_OPTIONS",
    "PARALLEL_MIN_ENV",
    "THREADED_PARTICLE_MIN",
    "function_address",
    "function_from_address",
    "jit_on_first_call",
    "jit_variants",
    "numpy_max",
    "numpy_twin",
    "parallel_min",
    "pin_dispatcher_uuid",
    "set_numpy_max",
    "set_parallel_min",
    "typed_function",
]

#: The one fast-math flag set of every FE and SPH kernel: LLVM may reassociate, contract into
#: FMAs, use reciprocals and ignore the sign of zero, but not assume that no value is NaN or
#: infinite (``nnan``/``ninf``): the FE kernels must see NaN volumes, and the SPH state update
#: takes ``max(p, pc)`` with ``pc = -inf`` (no tension cutoff), undefined under ``ninf``.
FASTMATH = {"nsz", "arcp", "contract", "reassoc"}  # a set: Numba takes no frozenset

#: The one option set of every package kernel (``numba.njit(**KERNEL_OPTIONS)``; the default of
#: :func:`jit_variants`). Numba keys its cache of compiled ``@overload`` implementations
#: (``np.empty``, ``max``, array zero-fill ...) by the caller's flags as well as the argument
#: types: kernels with three flag sets compiled ``np.empty(n, np.int64)`` three times and
#: ``max(a, b)`` four times in one first run. NumPy's error model also leaves out the
#: division-by-zero branches that Python's raises from.
KERNEL_OPTIONS: dict[str, Any] = {"cache": True, "error_model": "numpy", "fastmath": FASTMATH}

#: The options of a helper that only other kernels call: no CPython wrapper (the code that
#: unboxes every argument from Python objects, about 60-90 ms of first-run compile for a
#: helper of eight arrays) and no C wrapper. A helper compiled so must never be called from
#: Python: there is no entry point, and the call crashes the interpreter.
HELPER_OPTIONS: dict[str, Any] = {
    **KERNEL_OPTIONS,
    "no_cpython_wrapper": True,
    "no_cfunc_wrapper": True,
}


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


class _TypedFunction:
    """A jitted function as a kernel argument, its Numba type made once (see typed_function)."""

    __slots__ = ("_numba_type_", "dispatcher")

    def __init__(self, dispatcher: Any) -> None:
        self.dispatcher = dispatcher
        self._numba_type_ = numba.types.Dispatcher(dispatcher)

    def __call__(self, *args: Any) -> Any:
        return self.dispatcher(*args)


def typed_function(fn: Any) -> Any:
    """``fn`` (a jitted function) for a kernel that takes it as a dispatcher-typed argument.

    Numba cannot type a dispatcher in its C fast path: every call of a kernel with such an
    argument went back to Python to build ``types.Dispatcher(fn)`` again (its name from the
    dispatcher's ``repr``, then the interning), about 5 us an argument, 3 such arguments a
    step of an SPH part's pair loops (a call of the force pass with no rows: 13 us, 2.7 us with
    its two kernel functions given so). The wrapper carries the type as a plain attribute,
    which ``numba.typeof`` reads first; the compiled code is the same (the type is the
    dispatcher's own, interned), and a kernel compiled for ``fn`` runs for it unchanged.
    A value that is no dispatcher (a NumPy twin's Python function) is returned as it is.
    """
    if not isinstance(fn, _Dispatcher):
        return fn
    return _TypedFunction(fn)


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
        functools.update_wrapper(self, py_func)  # name, qualname, module, doc, __wrapped__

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


#: Environment variable: the work size from which a kernel of :func:`jit_variants` runs its
#: parallel variant (see :func:`parallel_min`); ``0`` runs every kernel in parallel.
PARALLEL_MIN_ENV = "FENICS_SPH_PARALLEL_MIN"

#: Default of :data:`PARALLEL_MIN_ENV`: 100 000 rows (particles, cells, nodes or neighbour-list
#: entries, with their headroom). A parallel variant costs about three times the compile time
#: of the serial one (``hex1_step``: 35 s against 11 s on a loaded 2-core host), seconds that a
#: small run never wins back from its threads. The ``make demo`` deck (552 particles, about
#: 50 000 list entries with headroom, 1728 hexahedra) stays well below it.
PARALLEL_MIN_DEFAULT = 100_000


#: ``threaded_min_size`` of the SPH per-particle passes (the state update, the packing of the
#: particles, the time step) and of the driver's per-node passes (kick, drift, gravity and
#: kinetic-energy sums): on more than one thread they run in parallel from 10 000 rows, where
#: an SPH part's pair loops (ten times as many list entries) already do. Serial, the SPH ones
#: were 2.2 of the 10.4 ms of a 2D dam-break step of 20 000 particles on two threads (on two
#: threads: 0.68 ms less a step, in an A/B); their parallel compile (about 5 s of CPU, 4 s more
#: for the driver's) is won back after some 7000 steps of such a part.
THREADED_PARTICLE_MIN = 10_000


def _size_from_env(name: str) -> int | None:
    """The non-negative integer in environment variable ``name``, None when unset or empty."""
    raw = os.environ.get(name, "").strip()
    if not raw:
        return None
    try:
        value = int(raw)
    except ValueError:
        raise ValueError(
            f"environment variable {name}={raw!r}: expected a non-negative integer"
        ) from None
    if value < 0:
        raise ValueError(f"environment variable {name}={raw!r}: must be >= 0")
    return value


def _parallel_min_from_env() -> int | None:
    return _size_from_env(PARALLEL_MIN_ENV)


_PARALLEL_MIN: list[int | None] = [_parallel_min_from_env()]


def parallel_min() -> int | None:
    """The work size from which every kernel runs its parallel (``prange``) variant, if set.

    The work size of a call is the largest leading dimension of its array arguments. Set by
    the environment variable ``FENICS_SPH_PARALLEL_MIN`` or :func:`set_parallel_min`; None
    (unset): each kernel's own threshold (:func:`jit_variants`), by default
    :data:`PARALLEL_MIN_DEFAULT`.
    """
    return _PARALLEL_MIN[0]


def set_parallel_min(n: int | None) -> None:
    """Set :func:`parallel_min` (``None``: back to the environment variable or the default).

    Args:
        n: the smallest work size that runs in parallel; 0 runs every kernel in parallel, a
            huge value none.
    """
    _set_size(_PARALLEL_MIN, n, _parallel_min_from_env, "set_parallel_min")


def _set_size(slot: list[Any], n: int | None, from_env: Any, name: str) -> None:
    """``slot[0] = n`` (checked >= 0), or the environment's value for None."""
    if n is None:
        slot[0] = from_env()
        return
    if int(n) < 0:
        raise ValueError(f"{name}: n = {n} must be >= 0")
    slot[0] = int(n)


def _renamed_copy(py_func: Any, suffix: str) -> Any:
    """The same code, globals and closure under another qualname (its own cache index).

    Numba's cache index key holds neither ``parallel`` nor the other flags: two dispatchers of
    one function with different options would overwrite each other's cache entries.
    """
    copy = types.FunctionType(
        py_func.__code__, py_func.__globals__, py_func.__name__ + suffix,
        py_func.__defaults__, py_func.__closure__,
    )  # fmt: skip
    copy.__qualname__ = py_func.__qualname__ + suffix
    copy.__module__ = py_func.__module__
    copy.__doc__ = py_func.__doc__
    copy.__kwdefaults__ = py_func.__kwdefaults__
    return copy


class _TwoVariantKernel:
    """A ``prange`` kernel as a serial and a parallel dispatcher (see :func:`jit_variants`)."""

    def __init__(
        self,
        py_func: Any,
        signature: Any,
        min_size: int,
        options: dict[str, Any],
        threaded_min_size: int | None = None,
    ) -> None:
        self.py_func = py_func
        self.signature = signature
        self.min_size = min_size
        self.threaded_min_size = threaded_min_size
        self._options = dict(options, parallel=True)
        self._serial: Any = None
        self._parallel: Any = None
        self.twin: Any = None  # a NumPy twin (numpy_twin) for calls below numpy_max() rows
        functools.update_wrapper(self, py_func)  # name, qualname, module, doc, __wrapped__

    def _jit(self, py_func: Any, options: dict[str, Any]) -> Any:
        if self.signature is None:
            return numba.njit(**options)(py_func)
        return numba.njit(self.signature, **options)(py_func)

    @property
    def serial(self) -> Any:
        """The serial dispatcher (``prange`` runs as ``range``), made on first access."""
        if self._serial is None:
            options = dict(self._options, parallel=False)
            self._serial = self._jit(_renamed_copy(self.py_func, "__serial"), options)
        return self._serial

    @property
    def parallel(self) -> Any:
        """The parallel dispatcher, made on first access."""
        if self._parallel is None:
            self._parallel = self._jit(self.py_func, self._options)
        return self._parallel

    def variant(self, size: int) -> Any:
        """The dispatcher a call of work size ``size`` runs (see :func:`parallel_min`).

        Or the NumPy twin (see :func:`numpy_twin`), for a serial call below :func:`numpy_max`.
        """
        threshold = _PARALLEL_MIN[0]
        if (
            self.twin is not None
            and size < _NUMPY_MAX[0]
            and (threshold is None or size < threshold)
        ):
            return self.twin
        if threshold is None:
            threshold = self.min_size
            low = self.threaded_min_size
            if low is not None and low <= size < threshold and numba.get_num_threads() > 1:
                threshold = low
        if size >= threshold:
            return self.parallel
        return self.serial

    def __call__(self, *args: Any) -> Any:
        return self.variant(_work_size(args))(*args)

    def call_rows(self, rows: int, *args: Any) -> Any:
        """Call with the serial or parallel variant chosen by ``rows``, the rows it works on.

        A call's work size is otherwise its largest array (a capacity): a pass over the few
        hundred ghost rows of 20 000-row arrays ran in parallel, a thread wake-up for
        microseconds of work. The NumPy twin is still chosen by the arrays (below
        :func:`numpy_max` rows the kernel is never compiled), and ``rows`` only decides
        between the compiled variants (the same source: they agree to round-off).
        """
        size = _work_size(args)
        kernel = self.variant(size)
        if kernel is not self.twin and rows < size:
            kernel = self.variant(max(rows, _NUMPY_MAX[0], 1) if self.twin is not None else rows)
        return kernel(*args)


def jit_variants(
    signature: Any = None,
    min_size: int = PARALLEL_MIN_DEFAULT,
    threaded_min_size: Any = None,  # int | None (Any: callers pass **dict[str, object])
    **options: Any,
) -> Any:
    """A ``prange`` kernel compiled serial for small calls and parallel for large ones.

    ``numba.njit(signature, parallel=True, **options)`` and the same function compiled with
    ``parallel=False`` (where ``prange`` is ``range``), each made and compiled (or loaded from
    the cache) at its first use: a run only pays for the variants it calls. A call whose
    largest leading array dimension is below ``min_size`` (or :func:`parallel_min` when that
    is set) runs the serial one: lowering a parfor costs about three times the compile time
    of the same loop serial, which a run of a few thousand particles and cells never wins
    back. Above it the parallel variant runs on any number of threads, also on one: a parfor
    body is compiled as its own function with ``noalias`` arrays, and was measured faster
    than the same loop serial (the one-point hexahedron step 2.2 against 2.7 ms at 20^3).
    Both variants run the same source, so they agree up to the order of reductions. Called
    only from Python (jitted callers cannot type the wrapper).

    ``threaded_min_size`` (below ``min_size``): the work size from which the parallel variant
    runs when Numba has more than one thread (:func:`numba.get_num_threads`) and
    :func:`parallel_min` is unset. For the per-particle passes of a part whose pair loops
    already run in parallel: on one thread nothing changes (no parallel compile), on two their
    serial time is what the second thread cannot take (see :data:`THREADED_PARTICLE_MIN`).
    """

    def wrap(py_func: Any) -> _TwoVariantKernel:
        return _TwoVariantKernel(
            py_func, signature, min_size, {**KERNEL_OPTIONS, **options}, threaded_min_size
        )

    return wrap


#: Environment variable: the work size (rows) below which a kernel with a NumPy twin runs
#: the twin (see :func:`numpy_twin`); ``0`` runs the kernels at every size.
NUMPY_MAX_ENV = "FENICS_SPH_NUMPY_MAX"

#: Default of :data:`NUMPY_MAX_ENV`. A first run compiles every kernel it calls, and a kernel
#: costs 50-100 ms of Numba's front end and LLVM even when its loop is a line (its CPython
#: wrapper alone about 4 ms an array argument); the driver's per-node passes, the SPH part's
#: per-particle scans and the neighbour search's binning were 18 such kernels and 2.4 s of the
#: 15 s the ``make demo`` deck (552 particles, 1728 hexahedra) compiled. Below 4096 rows
#: their NumPy twins take microseconds a call (a few whole-array operations), and no compile.
NUMPY_MAX_DEFAULT = 4096


def _numpy_max_from_env() -> int:
    value = _size_from_env(NUMPY_MAX_ENV)
    return NUMPY_MAX_DEFAULT if value is None else value


_NUMPY_MAX: list[int] = [_numpy_max_from_env()]


def numpy_max() -> int:
    """The work size (rows) below which a kernel with a NumPy twin runs the twin.

    Set by the environment variable ``FENICS_SPH_NUMPY_MAX`` or :func:`set_numpy_max`; by
    default :data:`NUMPY_MAX_DEFAULT`. A :func:`parallel_min` set at or below the size runs
    the kernel (a forced parallel call is a kernel's).
    """
    return _NUMPY_MAX[0]


def set_numpy_max(n: int | None) -> None:
    """Set :func:`numpy_max` (``None``: back to the environment variable or the default).

    Args:
        n: the smallest work size that runs the compiled kernel; 0 runs the kernels always.
    """
    _set_size(_NUMPY_MAX, n, _numpy_max_from_env, "set_numpy_max")


def _work_size(args: tuple[Any, ...]) -> int:
    """The largest leading dimension of the array arguments (the rows a call works on)."""
    size = 0
    for a in args:
        if isinstance(a, np.ndarray) and a.ndim > 0 and a.shape[0] > size:
            size = a.shape[0]
    return size


class _Twinned:
    """A jitted kernel and its NumPy twin, the twin called below :func:`numpy_max` rows."""

    def __init__(self, kernel: Any, twin: Any) -> None:
        self.kernel = kernel
        self.twin = twin
        functools.update_wrapper(self, kernel.py_func)

    def __call__(self, *args: Any) -> Any:
        if _work_size(args) < _NUMPY_MAX[0]:
            return self.twin(*args)
        return self.kernel(*args)

    def __getattr__(self, name: str) -> Any:  # the dispatcher's own (signatures, stats ...)
        kernel = self.__dict__.get("kernel")
        if kernel is None:
            raise AttributeError(name)
        return getattr(kernel, name)


def numpy_twin(twin: Any) -> Any:
    """Give a kernel called from Python a NumPy twin, run for calls below :func:`numpy_max` rows.

    ``twin`` takes the kernel's arguments and returns (and writes in place) what it does, to
    round-off: tests compare each pair on the same data (``tests/test_numpy_twins.py``). Applied
    over :func:`jit_variants` (the twin then stands for the serial variant below the size, and
    :func:`parallel_min` set to 0 still runs the parallel one) or over a ``numba.njit``
    dispatcher. The kernel is compiled only by a call of at least that many rows, so a small
    run compiles none of these.
    """

    def wrap(kernel: Any) -> Any:
        if isinstance(kernel, _TwoVariantKernel):
            kernel.twin = twin
            return kernel
        return _Twinned(kernel, twin)

    return wrap
