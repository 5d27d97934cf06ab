"""A compiled control step: ``substeps`` x (actuator + RK4) in one numba kernel.

:func:`fast_step` is a drop-in for :func:`~.integrate.step`: same arguments (external
force and water current included), same validation, same results.  The kernel does
not re-type the plant: it calls :func:`~.equations.derivative` (the function
:func:`~.plant.dynamics` calls with arrays), compiled by numba and inlined, with the
same RK4 update (:func:`~.equations.rk4_combine`) and the actuator of
:func:`~.integrate.actuate`.  No ``fastmath``, so no FMA contraction or
reassociation: on x86-64 with glibc it is bit-identical to the numpy path
(``tests/test_kernel.py`` asserts 1e-12, leaving room for a numpy whose SIMD
``sin``/``cos`` differ from libm by an ulp).

Why: numpy pays ~45 us of per-call overhead for every :func:`~.plant.dynamics` call,
so a single env (B = 1, N = 3) spends ~200 us per control step on overhead; the
kernel does the whole step for all vehicles in one call.

Two loop structures, the same arithmetic: per vehicle (:func:`advance_vehicle`: all
of one vehicle's sub-steps, then the next) and, for one vehicle model in still water
without an external force and at least ``CHUNK_MIN`` vehicles, per chunk of ``CHUNK``
vehicles (:func:`advance_chunk`: each RK4 stage as loops over the chunk, which LLVM
vectorises; ~2.4x faster at large batches).  Both are bit-identical to each other
(``tests/test_kernel.py``).  The fused env step (:mod:`auv_coord_env.envs.fused`)
calls the same two functions.

Shapes: the batch ``x.shape[:-1]`` (typically ``(B, N)``) is flattened to
``M = B * N`` vehicles; the coefficients are packed once by :func:`pack` into a
:class:`PackedPlant` holding a table of shape ``(M, n_coef)`` (one row per vehicle,
e.g. model mismatch) or ``(1, n_coef)`` (one vehicle model for all).

numba is optional (the ``fast`` extra, or ``pip install numba``).  Without it
:data:`NUMBA_AVAILABLE` is False and ``backend="auto"`` falls back to
:func:`~.integrate.step`.  The kernels are compiled lazily on first use and cached
on disk (``cache=True``, in ``__pycache__`` next to this file or numba's user cache
dir), so only the first process pays the compile time; :func:`warmup` compiles
explicitly (the plant kernels and every compiled step registered with
:func:`register_warmup`, e.g. the fused env step) and returns the seconds it took.
numba checks only the decorated function's own file for changes; the compiled
kernels here inline :mod:`.equations`, so its source is folded into their cache
stamp (:func:`cache_depends_on`): an edit of the equations recompiles them.  The
parallel kernel (``prange`` over vehicles, numba's default threading layer,
``NUMBA_NUM_THREADS`` respected) is used for ``M >= PARALLEL_THRESHOLD``.
"""

from __future__ import annotations

import hashlib
import math
import time
import weakref
from collections.abc import Callable
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from . import equations
from .equations import COLUMNS, N_COLUMNS, derivative, rk4_combine
from .integrate import step as _numpy_step
from .plant import PlantCoefficients

try:  # optional dependency
    import numba
    from numba import njit, prange
    from numba.extending import register_jitable

    NUMBA_AVAILABLE: bool = True
except ImportError:  # pragma: no cover - exercised where numba is absent
    numba = None  # type: ignore[assignment]
    NUMBA_AVAILABLE = False

__all__ = [
    "BACKENDS",
    "COLUMNS",
    "NUMBA_AVAILABLE",
    "PARALLEL_THRESHOLD",
    "PackedPlant",
    "cache_depends_on",
    "fast_step",
    "pack",
    "register_warmup",
    "warmup",
]

#: Vehicles (M = B * N) from which ``fast_step`` uses the parallel kernel.  Measured
#: with ``benchmarks/bench_plant.py`` on 2 cores (OpenMP layer): with idle cores the
#: prange kernel's fork/join cost (~8 us) pays off from ~100 vehicles (1.5-2.4x from
#: 300 on).  But when other processes keep the cores busy (the usual case on a shared
#: box) it fell to 0.01-0.3x of serial up to M = 3072 (its threads wait for time
#: slices) and to ~0.85x at M = 30720.  So the default is conservative: the single env
#: and the B = 1024 x N = 3 vector env stay on the serial kernel (predictable, 3-4x
#: numpy there); only very large batches go parallel.  ``parallel=True`` per call
#: opts in where cores are free; ``NUMBA_NUM_THREADS`` sets the thread count.
PARALLEL_THRESHOLD = 16384

#: Values of every ``backend=`` argument (this front, ``FleetCore``): ``"auto"``
#: (numba where installed and applicable), ``"numba"`` (ImportError without it) or
#: ``"numpy"`` (the reference path).
BACKENDS = ("auto", "numba", "numpy")
_INSTALL_HINT = (
    "numba is not installed: `pip install numba` (or install the package's `fast` extra, "
    "`pip install auv-coord-env[fast]`), or pass backend='numpy'/'auto'"
)

# The literal row tuple in ``_row`` below has one entry per column.
assert N_COLUMNS == 33, "equations.COLUMNS changed: update kernel._row"


# --------------------------------------------------------------------------- packing
@dataclass(frozen=True, eq=False)
class PackedPlant:
    """:class:`~.plant.PlantCoefficients` packed for the kernel.

    Attributes
    ----------
    params
        The coefficients it was packed from (``fast_step`` checks identity).
    batch_shape
        The batch shape ``x.shape[:-1]`` it was packed for.
    table
        Float64, C-contiguous, shape ``(M, len(COLUMNS))`` with ``M = prod(batch_shape)``
        or ``(1, len(COLUMNS))`` when one vehicle model serves the whole batch.
    rate_limited
        False when every ``rudder_rate_limit`` is infinite: then the actuator sets the
        rudder to the saturated command exactly, as :func:`~.integrate.actuate` does.
    """

    params: PlantCoefficients
    batch_shape: tuple[int, ...]
    table: np.ndarray
    rate_limited: bool

    @property
    def n_vehicles(self) -> int:
        """M = prod(batch_shape)."""
        return math.prod(self.batch_shape)


def pack(params: PlantCoefficients, batch_shape: tuple[int, ...]) -> PackedPlant:
    """Pack ``params`` (broadcastable to ``batch_shape``) into a :class:`PackedPlant`.

    The table's columns are :attr:`~.plant.PlantCoefficients.columns`, the tuple the
    numpy path reads.  Do this once per (params, batch shape) and pass the result to
    ``fast_step(..., packed=...)``; :func:`fast_step` otherwise keeps a small cache
    keyed on the ``params`` object.  ``params`` is treated as immutable.
    """
    if not isinstance(params, PlantCoefficients):
        raise TypeError(f"params: expected PlantCoefficients, got {type(params).__name__}")
    batch_shape = tuple(int(n) for n in batch_shape)
    p = params
    cols = p.columns
    try:
        shape = np.broadcast_shapes(batch_shape, *(np.shape(a) for a in cols))
    except ValueError:
        raise ValueError(
            f"params: coefficient shape {p.shape} does not broadcast to the batch shape "
            f"{batch_shape}"
        ) from None
    if shape != batch_shape:
        raise ValueError(
            f"params: coefficient shape {p.shape} does not broadcast to the batch shape "
            f"{batch_shape}"
        )
    if all(np.size(a) == 1 for a in cols):
        table = np.array([[float(np.reshape(a, ())) for a in cols]])
    else:
        table = np.stack(
            [np.broadcast_to(a, batch_shape).reshape(-1) for a in cols], axis=-1
        ).astype(np.float64)
    table = np.ascontiguousarray(table, dtype=np.float64)
    rate_limited = not bool(np.all(np.isinf(p.rudder_rate_limit)))
    return PackedPlant(params, batch_shape, table, rate_limited)


# ------------------------------------------------------------------- cache freshness
def _source_digest(*modules: object) -> str:
    h = hashlib.sha256()
    for mod in modules:
        h.update(Path(mod.__file__).read_bytes())  # type: ignore[attr-defined]
    return h.hexdigest()


def cache_depends_on(dispatcher: object, *modules: object) -> None:
    """Fold the sources of ``modules`` into a cached numba function's cache stamp.

    numba's on-disk cache is invalidated only when the decorated function's own
    file changes; a kernel that inlines functions of other modules (here
    :mod:`.equations`) would otherwise load stale machine code after an edit there.
    Uses numba's cache internals (``_cache._cache_file._source_stamp``, numba
    0.5x-0.6x); where they differ it does nothing (then delete the ``__pycache__``
    ``*.nbi``/``*.nbc`` files after editing the equations).
    """
    try:
        cache_file = dispatcher._cache._cache_file  # type: ignore[attr-defined]
        stamp = cache_file._source_stamp
    except AttributeError:  # pragma: no cover - another numba, or caching off
        return
    cache_file._source_stamp = (stamp, _source_digest(*modules))


# ------------------------------------------------------------------------ the kernel
if NUMBA_AVAILABLE:
    # The plant's equations, compiled where a jitted function calls them and
    # inlined into it (numba IR inlining); from Python they stay plain functions.
    for _fn in (equations.forces, equations.solve, equations.accelerations,
                equations.derivative, equations.rk4_combine, equations.x_rate,
                equations.z_rate):
        register_jitable(_fn)

    @njit(cache=True, inline="always")
    def clip_scalar(v, lo, hi):  # pragma: no cover
        """``np.clip`` for one float (NaN passes through, as in numpy)."""
        # Explicit comparisons, not min/max, to keep numpy's NaN semantics.
        if v < lo:
            v = lo
        if v > hi:
            v = hi
        return v

    @njit(cache=True, inline="always")
    def _row(tab, r):  # pragma: no cover
        """Row ``r`` of the packed table as a tuple of scalars (``cf[k]``, k indexing
        ``COLUMNS``): the equations then take no arrays, so calling them costs no
        refcounting, and the values stay in registers."""
        return (
            tab[r, 0], tab[r, 1], tab[r, 2], tab[r, 3], tab[r, 4], tab[r, 5],
            tab[r, 6], tab[r, 7], tab[r, 8], tab[r, 9], tab[r, 10], tab[r, 11],
            tab[r, 12], tab[r, 13], tab[r, 14], tab[r, 15], tab[r, 16], tab[r, 17],
            tab[r, 18], tab[r, 19], tab[r, 20], tab[r, 21], tab[r, 22], tab[r, 23],
            tab[r, 24], tab[r, 25], tab[r, 26], tab[r, 27], tab[r, 28], tab[r, 29],
            tab[r, 30], tab[r, 31], tab[r, 32],
        )

    # inline="always" (numba IR inlining): a real call per vehicle would incref and
    # decref its array arguments; inlined, the serial kernel is ~20% faster.
    @njit(cache=True, inline="always")
    def advance_vehicle(
        i, x, rudder, command, tab, ext, has_ext, cur, has_cur, rate_limited, h, substeps,
        x_out, r_out,
    ):  # pragma: no cover
        """Vehicle ``i``: ``substeps`` x (:func:`~.integrate.actuate` + RK4), into
        ``x_out[i]``, ``r_out[i]`` (may be ``x``, ``rudder``: read before written).

        ``x`` (M, 6), ``rudder`` and ``command`` (M,), ``tab`` the packed table (M or 1
        rows), ``ext`` (M, 3) used where ``has_ext``, ``cur`` (M, 2) earth-frame water
        velocity used where ``has_cur`` (both held over the step), ``h`` the sub-step.
        """
        cf = _row(tab, i if tab.shape[0] > 1 else 0)
        lim = cf[equations.C_RUDDER_LIMIT]
        max_move = cf[equations.C_RUDDER_RATE_LIMIT] * h
        target = clip_scalar(command[i], -lim, lim)
        e0 = e1 = e2 = 0.0
        if has_ext:
            e0 = ext[i, 0]
            e1 = ext[i, 1]
            e2 = ext[i, 2]
        cn = cd = 0.0
        if has_cur:
            cn = cur[i, 0]
            cd = cur[i, 1]
        hh = 0.5 * h
        h6 = h / 6.0
        d = rudder[i]
        x0 = x[i, 0]
        x1 = x[i, 1]
        x2 = x[i, 2]
        x3 = x[i, 3]
        x4 = x[i, 4]
        x5 = x[i, 5]
        for _ in range(substeps):
            if rate_limited:
                d = d + clip_scalar(target - d, -max_move, max_move)
            else:
                d = target
            # the four stages of rk4_step; a stage's state is x + f k (f = h/2, h/2, h)
            a0, a1, a2, a3, a4, a5 = derivative(
                cf, x0, x1, x2, math.sin(x5), math.cos(x5), d,
                e0, e1, e2, has_ext, cn, cd, has_cur)
            t5 = x5 + hh * a5
            b0, b1, b2, b3, b4, b5 = derivative(
                cf, x0 + hh * a0, x1 + hh * a1, x2 + hh * a2, math.sin(t5), math.cos(t5), d,
                e0, e1, e2, has_ext, cn, cd, has_cur)
            t5 = x5 + hh * b5
            c0, c1, c2, c3, c4, c5 = derivative(
                cf, x0 + hh * b0, x1 + hh * b1, x2 + hh * b2, math.sin(t5), math.cos(t5), d,
                e0, e1, e2, has_ext, cn, cd, has_cur)
            t5 = x5 + h * c5
            d0, d1, d2, d3, d4, d5 = derivative(
                cf, x0 + h * c0, x1 + h * c1, x2 + h * c2, math.sin(t5), math.cos(t5), d,
                e0, e1, e2, has_ext, cn, cd, has_cur)
            x0 = rk4_combine(x0, h6, a0, b0, c0, d0)
            x1 = rk4_combine(x1, h6, a1, b1, c1, d1)
            x2 = rk4_combine(x2, h6, a2, b2, c2, d2)
            x3 = rk4_combine(x3, h6, a3, b3, c3, d3)
            x4 = rk4_combine(x4, h6, a4, b4, c4, d4)
            x5 = rk4_combine(x5, h6, a5, b5, c5, d5)
        x_out[i, 0] = x0
        x_out[i, 1] = x1
        x_out[i, 2] = x2
        x_out[i, 3] = x3
        x_out[i, 4] = x4
        x_out[i, 5] = x5
        r_out[i] = d

    # ------------------------------------------------------------------------------
    # The same step for a chunk of vehicles at a time, "structure of arrays": each RK4
    # stage is a few loops over the chunk (stage arguments; sin and cos; the
    # derivative), so that LLVM vectorises the arithmetic loops (SIMD lanes = vehicles).
    # Element for element it is the same IEEE operations in the same order as
    # ``advance_vehicle`` (no fastmath, so no FMA contraction): bit-identical, ~2.4x
    # faster for large batches.  Only for one vehicle model (a one-row table) in still
    # water without an external force; everything else takes ``advance_vehicle``.
    CHUNK = 256  # vehicles per chunk: the scratch (~40 x CHUNK floats) stays in L2
    CHUNK_MIN = 16  # fewer vehicles: per vehicle (the chunk's scratch costs more)

    @njit(cache=True)
    def advance_chunk(start, n, x, rudder, command, tab, rate_limited, h, substeps,
                      x_out, r_out):  # pragma: no cover
        """Vehicles ``start .. start + n - 1`` (n <= CHUNK), one model (``tab[0]``), still
        water, no external force: what ``advance_vehicle`` does to each, into ``x_out`` /
        ``r_out`` (may be ``x`` / ``rudder``)."""
        cf = _row(tab, 0)
        lim = cf[equations.C_RUDDER_LIMIT]
        max_move = cf[equations.C_RUDDER_RATE_LIMIT] * h
        hh = 0.5 * h
        h6 = h / 6.0
        st = np.empty((7, CHUNK))  # u, w, q, x, z, theta, rudder
        k = np.empty((4, 6, CHUNK))  # the four stages' derivatives
        arg = np.empty((4, CHUNK))  # a stage's u, w, q, theta
        sc = np.empty((2, CHUNK))  # sin, cos of the stage's theta
        target = np.empty(CHUNK)
        for i in range(n):
            for c in range(6):
                st[c, i] = x[start + i, c]
            st[6, i] = rudder[start + i]
            target[i] = clip_scalar(command[start + i], -lim, lim)
        d = st[6]
        for _ in range(substeps):
            for i in range(n):
                if rate_limited:
                    d[i] = d[i] + clip_scalar(target[i] - d[i], -max_move, max_move)
                else:
                    d[i] = target[i]
            for stage in range(4):
                au, aw, aq, at = arg[0], arg[1], arg[2], arg[3]
                if stage == 0:
                    for i in range(n):
                        au[i] = st[0, i]
                        aw[i] = st[1, i]
                        aq[i] = st[2, i]
                        at[i] = st[5, i]
                else:
                    f = hh if stage < 3 else h
                    kp = k[stage - 1]
                    for i in range(n):
                        au[i] = st[0, i] + f * kp[0, i]
                        aw[i] = st[1, i] + f * kp[1, i]
                        aq[i] = st[2, i] + f * kp[2, i]
                        at[i] = st[5, i] + f * kp[5, i]
                ss, cc = sc[0], sc[1]
                for i in range(n):
                    ss[i] = math.sin(at[i])
                    cc[i] = math.cos(at[i])
                ks = k[stage]
                o0, o1, o2, o3, o4, o5 = ks[0], ks[1], ks[2], ks[3], ks[4], ks[5]
                for i in range(n):
                    r0, r1, r2, r3, r4, r5 = derivative(
                        cf, au[i], aw[i], aq[i], ss[i], cc[i], d[i],
                        0.0, 0.0, 0.0, False, 0.0, 0.0, False)
                    o0[i] = r0
                    o1[i] = r1
                    o2[i] = r2
                    o3[i] = r3
                    o4[i] = r4
                    o5[i] = r5
            for c in range(6):
                sv, k1, k2, k3, k4 = st[c], k[0, c], k[1, c], k[2, c], k[3, c]
                for i in range(n):
                    sv[i] = rk4_combine(sv[i], h6, k1[i], k2[i], k3[i], k4[i])
        for i in range(n):
            for c in range(6):
                x_out[start + i, c] = st[c, i]
            r_out[start + i] = d[i]

    @njit(cache=True)
    def _step_serial(x, rudder, command, tab, ext, has_ext, cur, has_cur, rate_limited, h,
                     substeps, x_out, r_out):  # pragma: no cover
        M = x.shape[0]
        if tab.shape[0] == 1 and not has_ext and not has_cur and M >= CHUNK_MIN:
            for start in range(0, M, CHUNK):
                advance_chunk(start, min(CHUNK, M - start), x, rudder, command, tab,
                              rate_limited, h, substeps, x_out, r_out)
            return
        for i in range(M):
            advance_vehicle(i, x, rudder, command, tab, ext, has_ext, cur, has_cur,
                            rate_limited, h, substeps, x_out, r_out)

    @njit(cache=True, parallel=True)
    def _step_parallel(x, rudder, command, tab, ext, has_ext, cur, has_cur, rate_limited, h,
                       substeps, x_out, r_out):  # pragma: no cover
        M = x.shape[0]
        if tab.shape[0] == 1 and not has_ext and not has_cur and M >= CHUNK_MIN:
            for c in prange((M + CHUNK - 1) // CHUNK):
                start = np.int64(c) * CHUNK
                advance_chunk(start, min(CHUNK, M - start), x, rudder, command, tab,
                              rate_limited, h, substeps, x_out, r_out)
            return
        for i in prange(M):
            # prange's index is unsigned; make it signed so row selection stays integer.
            advance_vehicle(np.int64(i), x, rudder, command, tab, ext, has_ext, cur, has_cur,
                            rate_limited, h, substeps, x_out, r_out)

    for _disp in (clip_scalar, _row, advance_vehicle, advance_chunk, _step_serial, _step_parallel):
        cache_depends_on(_disp, equations)


# ------------------------------------------------------------------------- the front
# params -> {batch_shape: PackedPlant}; entries vanish with their params object.
_PACK_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_NO_EXTERNAL = np.zeros((1, 3))
_NO_CURRENT = np.zeros((1, 2))


def _packed_for(params: PlantCoefficients, batch_shape: tuple[int, ...]) -> PackedPlant:
    try:
        per_shape = _PACK_CACHE[params]
    except (KeyError, TypeError):
        per_shape = {}
        try:
            _PACK_CACHE[params] = per_shape
        except TypeError:  # not weak-referenceable: pack every call (pack validates)
            return pack(params, batch_shape)
    packed = per_shape.get(batch_shape)
    if packed is None:
        if len(per_shape) >= 8:
            per_shape.clear()
        packed = per_shape[batch_shape] = pack(params, batch_shape)
    return packed


def _flat(a, batch_shape: tuple[int, ...], m: int, name: str, tail: tuple[int, ...] = ()):
    """``a`` as a C-contiguous float64 array of shape ``(m,) + tail``."""
    arr = np.asarray(a, dtype=np.float64)
    full = batch_shape + tail
    if arr.shape != full:
        try:
            arr = np.broadcast_to(arr, full)
        except ValueError:
            raise ValueError(
                f"{name}: shape {np.shape(a)} does not broadcast to {full}"
            ) from None
    return np.ascontiguousarray(arr.reshape((m,) + tail))


def fast_step(
    x: np.ndarray,
    rudder: np.ndarray,
    command: np.ndarray,
    params: PlantCoefficients,
    dt: float,
    substeps: int = 1,
    t: float = 0.0,
    external: np.ndarray | None = None,
    current: np.ndarray | None = None,
    *,
    packed: PackedPlant | None = None,
    backend: str = "auto",
    parallel: bool | None = None,
) -> tuple[np.ndarray, np.ndarray]:
    """:func:`~.integrate.step` through the compiled kernel (numba) where available.

    Parameters
    ----------
    x, rudder, command, params, dt, substeps, t, external, current
        As :func:`~.integrate.step`: state ``(..., 6)``, actual rudder [rad] and rudder
        command [rad] broadcastable to ``x.shape[:-1]``, coefficients broadcastable to
        it, control step [s] (> 0), sub-steps (>= 1), time [s] (unused: the plant is
        time invariant), optional body-frame force ``[X, Z, M]`` ``(..., 3)`` and
        earth-frame water velocity ``[north, down]`` [m/s] ``(..., 2)``, both held
        over the step.
    packed
        ``pack(params, x.shape[:-1])``, built once by the caller; without it a small
        cache keyed on ``params`` is used.  Must come from the same ``params``.
    backend
        ``"auto"`` (numba if installed, else numpy), ``"numba"`` (ImportError if not
        installed) or ``"numpy"`` (:func:`~.integrate.step` itself).
    parallel
        numba backend: use the ``prange`` kernel; ``None`` chooses it for
        ``M >= PARALLEL_THRESHOLD`` vehicles.

    Returns
    -------
    x_next, rudder_next
        Float64 arrays of shapes ``x.shape`` and ``x.shape[:-1]`` (new arrays; the
        inputs are not modified).  The rudder always has the batch shape, where
        :func:`~.integrate.step` returns the broadcast shape of its inputs (smaller
        only when rudder, command and params are all scalars).
    """
    if backend not in BACKENDS:
        raise ValueError(f"backend: expected one of {BACKENDS}, got {backend!r}")
    if backend == "numba" and not NUMBA_AVAILABLE:
        raise ImportError(_INSTALL_HINT)
    if backend == "numpy" or not NUMBA_AVAILABLE:
        return _numpy_step(x, rudder, command, params, dt, substeps, t, external, current)

    # Same checks and messages as integrate.step.
    if not (np.isfinite(dt) and dt > 0):
        raise ValueError(f"dt: must be a finite control step > 0 s, got {dt!r}")
    if not (isinstance(substeps, (int, np.integer)) and substeps >= 1):
        raise ValueError(f"substeps: must be an integer >= 1, got {substeps!r}")

    x = np.asarray(x, dtype=np.float64)
    if x.ndim < 1 or x.shape[-1] != 6:
        raise ValueError(f"x: expected shape (..., 6), got {x.shape}")
    batch_shape = x.shape[:-1]
    m = math.prod(batch_shape)
    if packed is None:
        packed = _packed_for(params, batch_shape)
    elif packed.params is not params:
        raise ValueError("packed: was built from a different params object")
    elif packed.batch_shape != batch_shape:
        raise ValueError(
            f"packed: built for batch shape {packed.batch_shape}, x has {batch_shape}"
        )
    xf = np.ascontiguousarray(x.reshape(m, 6))
    rf = _flat(rudder, batch_shape, m, "rudder")
    cmd = _flat(command, batch_shape, m, "command")
    if external is None:
        ef, has_ext = _NO_EXTERNAL, False
    else:
        ef, has_ext = _flat(external, batch_shape, m, "external", (3,)), True
    if current is None:
        cf, has_cur = _NO_CURRENT, False
    else:
        cf, has_cur = _flat(current, batch_shape, m, "current", (2,)), True
    x_out = np.empty((m, 6))
    r_out = np.empty(m)
    use_parallel = m >= PARALLEL_THRESHOLD if parallel is None else bool(parallel)
    kernel = _step_parallel if use_parallel else _step_serial
    kernel(xf, rf, cmd, packed.table, ef, has_ext, cf, has_cur, packed.rate_limited,
           float(dt / substeps), int(substeps), x_out, r_out)
    return x_out.reshape(x.shape), r_out.reshape(batch_shape)


# -------------------------------------------------------------------------- warm-up
# Compiled steps of other modules (e.g. the fused env step) that warmup() also runs.
_WARMUPS: list[Callable[[bool], None]] = []


def register_warmup(fn: Callable[[bool], None]) -> None:
    """Have :func:`warmup` also call ``fn(parallel)``, which compiles (or loads) the
    caller's kernels.  The fused env step (:mod:`auv_coord_env.envs.fused`)
    registers itself on import; registering the same function twice is a no-op."""
    if fn not in _WARMUPS:
        _WARMUPS.append(fn)


def warmup(parallel: bool = False) -> float:
    """Compile (or load from the on-disk cache) the kernels; returns the seconds taken.

    The plant kernels (still water, and with external force and current) and every
    step registered with :func:`register_warmup` (the fused env step once
    :mod:`auv_coord_env.envs` is imported).  ``parallel`` also compiles the
    ``prange`` kernels (used from ``PARALLEL_THRESHOLD`` vehicles or on request).
    The first process on a machine pays the compile time; ``cache=True`` stores the
    machine code, so later processes only load it.  Raises ImportError without numba.
    """
    if not NUMBA_AVAILABLE:
        raise ImportError(_INSTALL_HINT)
    from .plant import coefficients
    from .vehicle import PAPER_AUV

    params = coefficients(PAPER_AUV)
    x = np.zeros((1, 6))
    x[:, 0] = 1.0
    start = time.perf_counter()
    for use_parallel in (False, True) if parallel else (False,):
        for ext, cur in ((None, None), (np.zeros((1, 3)), np.zeros((1, 2)))):
            fast_step(x, np.zeros(1), np.zeros(1), params, 0.1, 1, external=ext, current=cur,
                      backend="numba", parallel=use_parallel)
    for fn in _WARMUPS:
        fn(parallel)
    return time.perf_counter() - start
