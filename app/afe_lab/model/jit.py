"""Compilation of the inner loop with numba.

The closed loop (plant, environment, controller, observers, RK4) runs in compiled
loops over small float arrays: in CPython every call on a 2×2 array costs 1–6 µs of
overhead, more than its arithmetic, and the paper's Simulation 1 takes 20 000 steps of
four stages each.  Compiled, a step costs a few microseconds.

``njit`` compiles with numba's on-disk cache.  numba invalidates a cached function
when its own file changes, but not when a function it calls in another file does; so
the cache lives in a folder named after a hash of every module that holds compiled
code (:data:`KERNEL_MODULES`; ``~/.cache/afe-lab/numba-<hash>``, or under
``AFE_LAB_CACHE_DIR``): any change to them compiles afresh, and no stale machine code
survives an upgrade.  The first run
after an install compiles for about a minute; later runs load in about a second.

The step itself (:func:`~afe_lab.loop.closed_loop.advance` and everything it calls) is
compiled without reference counting (:func:`njit_kernel`, and :func:`njit_leaf` and
:func:`njit_inline` for what is inlined into it): without numba's reference counting (NRT), so it
allocates nothing.  Its temporaries come from one preallocated float array, the
*scratch*, used as a stack: a function takes the views it needs from the front with
:func:`take` and hands the rest (``scratch[c:]``) to the functions it calls; a matrix
is such a view seen in two or three dimensions by :func:`c_view` (not ``reshape``).  Measured
here (a 2-joint Newton–Euler pass): 555 ns as an ordinary compiled call, 206 ns with
reference counting off; the atomic increments and decrements of every array's count
cost more than the arithmetic.

``AFE_LAB_NO_JIT=1`` (or numba missing) runs the very same functions as plain Python:
slow, but the same code and the same numbers.
"""

from __future__ import annotations

import hashlib
import os
from collections.abc import Callable, Sequence
from pathlib import Path
from typing import Any, TypeVar

from ..import_costs import defer_unused_imports, load_cached_without_refresh

F = TypeVar("F", bound=Callable[..., Any])

JIT_ENABLED = os.environ.get("AFE_LAB_NO_JIT", "") in ("", "0")


#: The modules with compiled functions (a new one must be added here).
KERNEL_MODULES = ("model/jit", "model/smallmat", "model/arrays", "model/kinematics",
                  "model/rnea", "model/linalg", "loop/signals", "loop/environment",
                  "loop/layout", "loop/friction", "loop/plant", "loop/controller",
                  "loop/observers", "loop/closed_loop", "loop/external",
                  "float_digits", "float_text_compiled")


def _source_hash() -> str:
    digest = hashlib.sha256()
    folder = Path(__file__).resolve().parent.parent  # the afe_lab package
    for name in KERNEL_MODULES:
        digest.update(name.encode())
        digest.update((folder / f"{name}.py").read_bytes())
    return digest.hexdigest()[:16]


def cache_dir() -> Path:
    base = os.environ.get("AFE_LAB_CACHE_DIR") or os.path.join(
        os.environ.get("XDG_CACHE_HOME") or os.path.join(os.path.expanduser("~"), ".cache"),
        "afe-lab",
    )
    return Path(base) / f"numba-{_source_hash()}"


defer_unused_imports()  # numpy.f2py, which numba's BLAS check would run: 0.11 s a start

try:  # pragma: no cover - exercised by the environment, not by a test
    import numba as _numba

    _numba.config.CACHE_DIR = str(cache_dir())
    load_cached_without_refresh()  # numba's registries wait for a compile: 0.2 s a start
except ImportError:  # pragma: no cover
    _numba = None
    JIT_ENABLED = False


def njit_leaf(func: F) -> F:
    """A compiled helper, inlined into its compiled callers by LLVM
    (``forceinline``: LLVM's ``alwaysinline``), compiled without reference counting.

    Speed, measured here: a call between compiled functions costs a few hundred ns
    when it passes many arrays (each array argument is unpacked and re-packed), more
    than a 2-joint Newton–Euler pass itself; inlined, it costs nothing.  Compile time:
    numba's own inlining (``inline="always"``) translates and types the helper again
    at every call site (the kernel has about a hundred), which was most of a cold
    start; LLVM inlines the one compiled body.  Not only small helpers: the plant's
    Newton–Euler passes (:func:`~afe_lab.model.rnea.mass_and_bias_into` and what it
    calls) and the contact force, as leaves, took the plant's half of a right-hand side
    from 745 to 455 ns and the step from 9.1–9.8 to 7.9–8.1 µs (2026-12-23, interleaved),
    the cold start within its noise (41–49 s against 45 s); the controller's (Slotine–Li,
    J̇, the pseudo-inverse, the tool frames) measured no gain as leaves and stay compiled
    calls.  Called from Python, the function runs compiled on its own.  It may not
    allocate (no reference counting), and an array it returns (a view, as :func:`take`
    returns) may only go to code that counts no references either (:func:`njit_kernel`,
    another leaf): reference-counted code (:func:`njit`) would release it, and the
    array it views, once too often.
    """
    if not JIT_ENABLED or _numba is None:
        return func
    return _numba.njit(cache=True, nogil=True, error_model="numpy",  # type: ignore[return-value]
                       _nrt=False, forceinline=True)(func)


def njit_kernel(func: F) -> F:
    """numba.njit without reference counting (``_nrt=False``): for functions that
    allocate nothing (their temporaries come from a scratch array, see :func:`take`).
    An array may only be returned if it is an argument itself."""
    if not JIT_ENABLED or _numba is None:
        return func
    return _numba.njit(cache=True, nogil=True, error_model="numpy",  # type: ignore[return-value]
                       _nrt=False)(func)


def njit_inline(func: F) -> F:
    """A compiled function that numba inlines where it is called (``inline="always"``,
    at the level of numba's IR): for a large function with one call site in a kernel,
    such as the closed loop's right-hand side in the RK4 loop of
    :func:`~afe_lab.loop.closed_loop.advance`.

    Measured here (2026-12-23): a call between compiled functions passes every array of
    its arguments (~50 for the closed loop's right-hand side, about 0.25 µs a call, four
    calls a step); and every compiled function is finalized as a library of its own,
    which re-optimizes everything it links (15 s of a cold start for the right-hand
    side, whose callees had been optimized already).  Inlined by numba, it is typed at
    its call site and optimized once, inside the caller: the step 12.1 → 11.1 µs, a
    cold start 49–52 → 39–41 s, the traces bit for bit the same.  Each call site types
    it again, and LLVM optimizes each copy (four copies of the right-hand side took
    minutes): keep one call site (see :func:`njit_leaf` for small helpers).  Called
    from Python, it runs compiled on its own, without reference counting
    (:func:`njit_kernel`).
    """
    if not JIT_ENABLED or _numba is None:
        return func
    return _numba.njit(cache=True, nogil=True, error_model="numpy",  # type: ignore[return-value]
                       _nrt=False, inline="always")(func)


@njit_leaf
def take(scratch: Any, used: int, size: int) -> tuple[Any, int]:
    """(scratch[used : used + size], used + size): the next ``size`` floats of scratch.

    Raises when the scratch is too small (a bug: its size comes from
    :func:`~afe_lab.loop.layout.scratch_size`), rather than writing past its end.
    """
    if used + size > scratch.shape[0]:
        raise ValueError("afe-lab kernel: the scratch array is too small")
    return scratch[used : used + size], used + size


def c_view(buf: Any, shape: tuple[int, ...]) -> Any:
    """``buf`` (a contiguous 1-D array) seen as a C-ordered array of ``shape``, without
    a copy: ``buf.reshape(shape)``, as compiled code can inline it.

    numba compiles ``reshape`` into a call of a C helper
    (``numba_attempt_nocopy_reshape``) that LLVM cannot inline, and the strides it
    writes are unknown to the code that indexes the view.  Measured here (``perf`` on
    paper-sim1's step, 2026-12-23): about 5 % of the step inside that helper, for some 20
    views of scratch per right-hand side.  Compiled, this builds the view in place
    (strides from the shape, known to LLVM), and raises when the sizes differ, as
    ``reshape`` does: the step 11.4–14.8 → 9.1–9.4 µs (five interleaved pairs), the
    traces bit for bit the same.  Only for a C-contiguous 1-D array (a typing error
    otherwise), such as a view from :func:`take`.
    """
    return buf.reshape(shape)


c_view_python = c_view

if _numba is not None and JIT_ENABLED:
    from numba.core import cgutils as _cgutils
    from numba.core import types as _types
    from numba.core.imputils import impl_ret_borrowed as _borrowed
    from numba.extending import intrinsic as _intrinsic
    from numba.np.arrayobj import make_array as _make_array
    from numba.np.arrayobj import populate_array as _populate_array

    @_intrinsic
    def _c_view_of(typingctx: Any, buf: Any, shape: Any) -> Any:
        """The view of :func:`c_view` (its sizes checked), built in LLVM IR."""
        if not (isinstance(buf, _types.Array) and buf.ndim == 1 and buf.layout == "C"
                and isinstance(shape, _types.BaseTuple) and len(shape) > 0
                and all(isinstance(d, _types.Integer) for d in shape)):
            return None
        nd = len(shape)
        view_type = buf.copy(ndim=nd, layout="C")

        def codegen(context: Any, builder: Any, sig: Any, args: Any) -> Any:
            intp = context.get_value_type(_types.intp)
            src = _make_array(sig.args[0])(context, builder, args[0])
            dims = [context.cast(builder, builder.extract_value(args[1], k),
                                 sig.args[1][k], _types.intp) for k in range(nd)]
            size = intp(1)
            for d in dims:
                size = builder.mul(size, d)
            with builder.if_then(builder.icmp_signed("!=", size, src.nitems),
                                 likely=False):
                context.call_conv.return_user_exc(
                    builder, ValueError, ("c_view: the shape does not hold the array's "
                                          "elements",))
            strides = [src.itemsize] * nd
            for k in range(nd - 2, -1, -1):
                strides[k] = builder.mul(strides[k + 1], dims[k + 1])
            view = _make_array(view_type)(context, builder)
            _populate_array(view, data=src.data, shape=_cgutils.pack_array(builder, dims),
                            strides=_cgutils.pack_array(builder, strides),
                            itemsize=src.itemsize, meminfo=src.meminfo, parent=src.parent)
            return _borrowed(context, builder, view_type, view._getvalue())

        return view_type(buf, shape), codegen

    # compiled code calls the intrinsic itself: a function around it would return a
    # new array, which numba refuses without reference counting
    c_view = _c_view_of  # type: ignore[assignment]


def njit(func: F) -> F:
    """numba.njit(cache=True, nogil=True) when enabled, else the function itself.

    nogil: a compiled loop releases the GIL, so the lab can step sessions in threads.
    """
    if not JIT_ENABLED or _numba is None:
        return func
    return _numba.njit(cache=True, nogil=True, error_model="numpy")(func)  # type: ignore[return-value]


def compiled_entry(dispatcher: Any, args: Sequence[Any]) -> Callable[..., Any] | None:
    """The machine code of ``dispatcher`` for the types of ``args`` (compiled, or loaded
    from the cache, if it is not yet), to call without numba's dispatch; None without
    numba.

    A call through the dispatcher first works out the numba type of every argument and
    looks the version up: about 15 µs for the step's ~70 arrays, as much as one whole
    1 ms step of the SCARA, and the lab calls the step 50 times a second per student.
    Working the types out here costs more (about 1 ms): resolve once, keep the entry.
    It unboxes the arguments as the types it was compiled for and checks none of them:
    call it only with arguments of exactly the types of ``args`` (the same objects, or
    new ones of the same dtype, layout and type; resolve again after anything that
    could change a type)."""
    if not JIT_ENABLED or _numba is None or not hasattr(dispatcher, "typeof_pyval"):
        return None
    signature = tuple(dispatcher.typeof_pyval(a) for a in args)
    return dispatcher.compile(signature)  # type: ignore[no-any-return]
