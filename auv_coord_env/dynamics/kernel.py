"""A compiled control step: ``substeps`` x (actuator + RK4) in one numba kernel.

:func:`fast_step` is a drop-in for :func:`~.integrate.step`: same arguments, same
validation, same results.  The kernel repeats the arithmetic of
:func:`~.plant.dynamics`, :func:`~.integrate.actuate` and :func:`~.integrate.rk4_step`
operation for operation (same association order, no ``fastmath``, so no FMA
contraction or reassociation); on x86-64 with glibc it was measured bit-identical to
the numpy path (``tests/test_kernel.py`` asserts 1e-12, leaving room for a numpy whose
SIMD ``sin``/``cos`` differ from libm by an ulp).  Keep the two
in step: a change to the plant formulas must be made here too, and the tests fail
otherwise.

Why: numpy pays ~45 us of per-call overhead for every :func:`~.plant.dynamics` call,
so a single env (B = 1, N = 3) spends ~200 us per control step on overhead; the
kernel does the whole step for all vehicles in one call.

Two loop structures, the same arithmetic: per vehicle (``_advance``: all of one
vehicle's sub-steps, then the next) and, for one vehicle model in still water
without an external force and at least ``CHUNK_MIN`` vehicles, per chunk of
``CHUNK`` vehicles (``_advance_chunk``: each RK4 stage as loops over the chunk, which
LLVM vectorises; ~2.4x faster at large batches).  Both are bit-identical to each
other (``tests/test_kernel.py``).

Shapes: the batch ``x.shape[:-1]`` (typically ``(B, N)``) is flattened to
``M = B * N`` vehicles; the coefficients are packed once by :func:`pack` into a
:class:`PackedPlant` holding a table of shape ``(M, n_coef)`` (one row per vehicle)
or ``(1, n_coef)`` (one vehicle model for all).

numba is optional (the ``fast`` extra, or ``pip install numba``).  Without it
:data:`NUMBA_AVAILABLE` is False and ``backend="auto"`` falls back to
:func:`~.integrate.step`.  The kernels are compiled lazily on first use and cached
on disk (``cache=True``, in ``__pycache__`` next to this file or numba's user cache
dir), so only the first process pays the compile time; :func:`warmup` compiles
explicitly and returns the seconds it took.  The parallel kernel (``prange`` over
vehicles, numba's default threading layer, ``NUMBA_NUM_THREADS`` respected) is used
for ``M >= PARALLEL_THRESHOLD``.
"""

from __future__ import annotations

import math
import time
import weakref
from dataclasses import dataclass

import numpy as np

from .integrate import step as _numpy_step
from .plant import PlantCoefficients

try:  # optional dependency
    import numba
    from numba import njit, prange

    NUMBA_AVAILABLE: bool = True
except ImportError:  # pragma: no cover - exercised where numba is absent
    numba = None
    NUMBA_AVAILABLE = False

__all__ = [
    "COLUMNS",
    "NUMBA_AVAILABLE",
    "PARALLEL_THRESHOLD",
    "PackedPlant",
    "fast_step",
    "pack",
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

#: Columns of the packed coefficient table.  ``net``, ``restore_s``, ``restore_c``,
#: ``m_zg`` and ``m_xg`` are sub-expressions of :func:`~.plant.dynamics` that depend on
#: parameters only; computing them once gives the same values as computing them
#: every call (same operands, same operations).  ``_advance`` reads a row by position
#: (a 32-entry tuple): keep it in step with this list.
COLUMNS = (
    "thrust", "X_uu", "X_wq", "net", "mass", "x_g", "z_g",
    "Z_uw", "Z_uq", "Z_uud", "Z_ww", "Z_qq",
    "M_uw", "M_uq", "M_uud", "M_ww", "M_qq",
    "restore_s", "restore_c", "m_zg", "m_xg",
    "rudder_limit", "rudder_rate_limit",
    "minv00", "minv01", "minv02",
    "minv10", "minv11", "minv12",
    "minv20", "minv21", "minv22",
)
(
    _THRUST, _X_UU, _X_WQ, _NET, _MASS, _X_G, _Z_G,
    _Z_UW, _Z_UQ, _Z_UUD, _Z_WW, _Z_QQ,
    _M_UW, _M_UQ, _M_UUD, _M_WW, _M_QQ,
    _RESTORE_S, _RESTORE_C, _M_ZG, _M_XG,
    _RUDDER_LIMIT, _RUDDER_RATE_LIMIT,
    _MI00, _MI01, _MI02,
    _MI10, _MI11, _MI12,
    _MI20, _MI21, _MI22,
) = range(len(COLUMNS))
_N_COLUMNS = len(COLUMNS)

_BACKENDS = ("auto", "numba", "numpy")
_INSTALL_HINT = (
    "numba is not installed: `pip install numba` (or install the package's `fast` extra, "
    "`pip install auv-coord-env[fast]`), or pass backend='numpy'/'auto'"
)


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

    Do this once per (params, batch shape) and pass the result to
    ``fast_step(..., packed=...)``; :func:`fast_step` otherwise keeps a small cache
    keyed on the ``params`` object.  ``params`` is treated as immutable.
    """
    if not isinstance(params, PlantCoefficients):
        raise TypeError(f"params: expected PlantCoefficients, got {type(params).__name__}")
    batch_shape = tuple(int(n) for n in batch_shape)
    p = params
    derived = {
        "net": np.asarray(p.weight - p.buoyancy),
        "restore_s": np.asarray(p.z_g * p.weight - p.z_b * p.buoyancy),
        "restore_c": np.asarray(p.x_g * p.weight - p.x_b * p.buoyancy),
        "m_zg": np.asarray(p.mass * p.z_g),
        "m_xg": np.asarray(p.mass * p.x_g),
    }
    minv = np.asarray(p.minv, dtype=np.float64)
    for i in range(3):
        for j in range(3):
            derived[f"minv{i}{j}"] = minv[..., i, j]
    fields = {
        name: derived[name] if name in derived else np.asarray(getattr(p, name))
        for name in COLUMNS
    }
    try:
        shape = np.broadcast_shapes(batch_shape, *(np.shape(a) for a in fields.values()))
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
    one_model = all(np.size(a) == 1 for a in fields.values())
    if one_model:
        table = np.array([[float(np.reshape(a, ())) for a in fields.values()]])
    else:
        table = np.stack(
            [np.broadcast_to(a, batch_shape).reshape(-1) for a in fields.values()], axis=-1
        ).astype(np.float64)
    table = np.ascontiguousarray(table, dtype=np.float64)
    rate_limited = not bool(np.all(np.isinf(p.rudder_rate_limit)))
    return PackedPlant(params, batch_shape, table, rate_limited)


# ------------------------------------------------------------------------ the kernel
if NUMBA_AVAILABLE:

    @njit(cache=True, inline="always")
    def _clip(v, lo, hi):  # pragma: no cover
        """``np.clip`` for one float (NaN passes through, as in numpy)."""
        # Explicit comparisons, not min/max, to keep numpy's NaN semantics.
        if v < lo:  # noqa: PLR1730
            v = lo
        if v > hi:  # noqa: PLR1730
            v = hi
        return v

    @njit(cache=True)
    def _deriv(cf, u, w, q, th, delta, e0, e1, e2, has_ext):  # pragma: no cover
        """Scalar copy of :func:`~.plant.dynamics`, same operation order.

        ``cf`` is one table row as a tuple (see :data:`COLUMNS`); ``e0, e1, e2`` the
        external force, added only where ``has_ext`` (adding 0.0 would turn -0.0 into
        +0.0 and break bit-equality with the numpy path).
        """
        s = math.sin(th)
        c = math.cos(th)
        uw = u * w
        uq = u * q
        uu = u * u
        m = cf[_MASS]
        net = cf[_NET]
        fx = (
            cf[_THRUST] + cf[_X_UU] * u * abs(u) + cf[_X_WQ] * w * q - net * s
            - m * (w * q - cf[_X_G] * q * q)
        )
        fz = (
            cf[_Z_UW] * uw + cf[_Z_UQ] * uq + cf[_Z_UUD] * uu * delta
            + cf[_Z_WW] * w * abs(w) + cf[_Z_QQ] * q * abs(q)
            + net * c + m * (uq + cf[_Z_G] * q * q)
        )
        fm = (
            cf[_M_UW] * uw + cf[_M_UQ] * uq + cf[_M_UUD] * uu * delta
            + cf[_M_WW] * w * abs(w) + cf[_M_QQ] * q * abs(q)
            - cf[_RESTORE_S] * s
            - cf[_RESTORE_C] * c
            - cf[_M_ZG] * w * q - cf[_M_XG] * uq
        )
        if has_ext:
            fx = fx + e0
            fz = fz + e1
            fm = fm + e2
        du = cf[_MI00] * fx + cf[_MI01] * fz + cf[_MI02] * fm
        dw = cf[_MI10] * fx + cf[_MI11] * fz + cf[_MI12] * fm
        dq = cf[_MI20] * fx + cf[_MI21] * fz + cf[_MI22] * fm
        return du, dw, dq, u * c + w * s, -u * s + w * c, q

    # inline="always" (numba IR inlining): a real call per vehicle would incref and
    # decref its seven array arguments; inlined, the serial kernel is ~20% faster.
    @njit(cache=True, inline="always")
    def _advance(
        i, x, rudder, command, tab, ext, has_ext, rate_limited, h, substeps, x_out, r_out
    ):  # pragma: no cover
        """Vehicle ``i``: ``substeps`` x (:func:`~.integrate.actuate` + RK4), in place."""
        # The table row as a tuple of scalars (cf[k] is tab[r, k], k indexing COLUMNS):
        # _deriv then takes no arrays, so calling it costs no refcounting, and the
        # values stay in registers.  Measured against reading ``tab`` inside an
        # IR-inlined _deriv: as fast, and compiles in ~2 s instead of ~5 s.
        r = i if tab.shape[0] > 1 else 0
        cf = (
            tab[r, 0], tab[r, 1], tab[r, 2], tab[r, 3],
            tab[r, 4], tab[r, 5], tab[r, 6], tab[r, 7],
            tab[r, 8], tab[r, 9], tab[r, 10], tab[r, 11],
            tab[r, 12], tab[r, 13], tab[r, 14], tab[r, 15],
            tab[r, 16], tab[r, 17], tab[r, 18], tab[r, 19],
            tab[r, 20], tab[r, 21], tab[r, 22], tab[r, 23],
            tab[r, 24], tab[r, 25], tab[r, 26], tab[r, 27],
            tab[r, 28], tab[r, 29], tab[r, 30], tab[r, 31],
        )
        lim = cf[_RUDDER_LIMIT]
        max_move = cf[_RUDDER_RATE_LIMIT] * h
        target = _clip(command[i], -lim, lim)
        e0 = e1 = e2 = 0.0
        if has_ext:
            e0 = ext[i, 0]
            e1 = ext[i, 1]
            e2 = ext[i, 2]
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
                d = d + _clip(target - d, -max_move, max_move)
            else:
                d = target
            a0, a1, a2, a3, a4, a5 = _deriv(cf, x0, x1, x2, x5, d, e0, e1, e2, has_ext)
            b0, b1, b2, b3, b4, b5 = _deriv(
                cf, x0 + hh * a0, x1 + hh * a1, x2 + hh * a2, x5 + hh * a5,
                d, e0, e1, e2, has_ext,
            )
            c0, c1, c2, c3, c4, c5 = _deriv(
                cf, x0 + hh * b0, x1 + hh * b1, x2 + hh * b2, x5 + hh * b5,
                d, e0, e1, e2, has_ext,
            )
            d0, d1, d2, d3, d4, d5 = _deriv(
                cf, x0 + h * c0, x1 + h * c1, x2 + h * c2, x5 + h * c5,
                d, e0, e1, e2, has_ext,
            )
            # x + (h/6) * (k1 + 2 (k2 + k3) + k4), as rk4_step associates it.
            x0 = x0 + h6 * (a0 + 2.0 * (b0 + c0) + d0)
            x1 = x1 + h6 * (a1 + 2.0 * (b1 + c1) + d1)
            x2 = x2 + h6 * (a2 + 2.0 * (b2 + c2) + d2)
            x3 = x3 + h6 * (a3 + 2.0 * (b3 + c3) + d3)
            x4 = x4 + h6 * (a4 + 2.0 * (b4 + c4) + d4)
            x5 = x5 + h6 * (a5 + 2.0 * (b5 + c5) + d5)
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
    # ``_advance`` (no fastmath, so no FMA contraction): bit-identical, ~2.4x faster for
    # large batches.  Only for one vehicle model (a one-row table) in still water
    # without an external force; everything else takes ``_advance``.
    CHUNK = 256  # vehicles per chunk: the scratch (~40 x CHUNK floats) stays in L2
    CHUNK_MIN = 16  # fewer vehicles: per vehicle (the chunk's scratch costs more)

    @njit(cache=True, inline="always")
    def _deriv_into(cf, u, w, q, s, c, delta, o0, o1, o2, o3, o4, o5, i):  # pragma: no cover
        """:func:`_deriv` (no external force) from sin/cos given, written to ``o*[i]``."""
        uw = u * w
        uq = u * q
        uu = u * u
        m = cf[_MASS]
        net = cf[_NET]
        fx = (
            cf[_THRUST] + cf[_X_UU] * u * abs(u) + cf[_X_WQ] * w * q - net * s
            - m * (w * q - cf[_X_G] * q * q)
        )
        fz = (
            cf[_Z_UW] * uw + cf[_Z_UQ] * uq + cf[_Z_UUD] * uu * delta
            + cf[_Z_WW] * w * abs(w) + cf[_Z_QQ] * q * abs(q)
            + net * c + m * (uq + cf[_Z_G] * q * q)
        )
        fm = (
            cf[_M_UW] * uw + cf[_M_UQ] * uq + cf[_M_UUD] * uu * delta
            + cf[_M_WW] * w * abs(w) + cf[_M_QQ] * q * abs(q)
            - cf[_RESTORE_S] * s
            - cf[_RESTORE_C] * c
            - cf[_M_ZG] * w * q - cf[_M_XG] * uq
        )
        o0[i] = cf[_MI00] * fx + cf[_MI01] * fz + cf[_MI02] * fm
        o1[i] = cf[_MI10] * fx + cf[_MI11] * fz + cf[_MI12] * fm
        o2[i] = cf[_MI20] * fx + cf[_MI21] * fz + cf[_MI22] * fm
        o3[i] = u * c + w * s
        o4[i] = -u * s + w * c
        o5[i] = q

    @njit(cache=True)
    def _advance_chunk(start, n, x, rudder, command, tab, rate_limited, h, substeps,
                       x_out, r_out):  # pragma: no cover
        """Vehicles ``start .. start + n - 1`` (n <= CHUNK), one model (``tab[0]``), still
        water: what ``_advance`` does to each, in place into ``x_out`` / ``r_out``."""
        cf = (
            tab[0, 0], tab[0, 1], tab[0, 2], tab[0, 3],
            tab[0, 4], tab[0, 5], tab[0, 6], tab[0, 7],
            tab[0, 8], tab[0, 9], tab[0, 10], tab[0, 11],
            tab[0, 12], tab[0, 13], tab[0, 14], tab[0, 15],
            tab[0, 16], tab[0, 17], tab[0, 18], tab[0, 19],
            tab[0, 20], tab[0, 21], tab[0, 22], tab[0, 23],
            tab[0, 24], tab[0, 25], tab[0, 26], tab[0, 27],
            tab[0, 28], tab[0, 29], tab[0, 30], tab[0, 31],
        )
        lim = cf[_RUDDER_LIMIT]
        max_move = cf[_RUDDER_RATE_LIMIT] * h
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
            target[i] = _clip(command[start + i], -lim, lim)
        d = st[6]
        for _ in range(substeps):
            for i in range(n):
                if rate_limited:
                    d[i] = d[i] + _clip(target[i] - d[i], -max_move, max_move)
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
                    _deriv_into(cf, au[i], aw[i], aq[i], ss[i], cc[i], d[i],
                                o0, o1, o2, o3, o4, o5, i)
            # x + (h/6) * (k1 + 2 (k2 + k3) + k4), as rk4_step associates it.
            for c in range(6):
                sv, k1, k2, k3, k4 = st[c], k[0, c], k[1, c], k[2, c], k[3, c]
                for i in range(n):
                    sv[i] = sv[i] + h6 * (k1[i] + 2.0 * (k2[i] + k3[i]) + k4[i])
        for i in range(n):
            for c in range(6):
                x_out[start + i, c] = st[c, i]
            r_out[start + i] = d[i]

    @njit(cache=True)
    def _step_serial(
        x, rudder, command, tab, ext, has_ext, rate_limited, h, substeps, x_out, r_out
    ):  # pragma: no cover
        M = x.shape[0]
        if tab.shape[0] == 1 and not has_ext and M >= CHUNK_MIN:
            for start in range(0, M, CHUNK):
                _advance_chunk(start, min(CHUNK, M - start), x, rudder, command, tab,
                               rate_limited, h, substeps, x_out, r_out)
            return
        for i in range(M):
            _advance(i, x, rudder, command, tab, ext, has_ext, rate_limited, h, substeps,
                     x_out, r_out)

    @njit(cache=True, parallel=True)
    def _step_parallel(
        x, rudder, command, tab, ext, has_ext, rate_limited, h, substeps, x_out, r_out
    ):  # pragma: no cover
        M = x.shape[0]
        if tab.shape[0] == 1 and not has_ext and M >= CHUNK_MIN:
            for c in prange((M + CHUNK - 1) // CHUNK):
                start = np.int64(c) * CHUNK
                _advance_chunk(start, min(CHUNK, M - start), x, rudder, command, tab,
                               rate_limited, h, substeps, x_out, r_out)
            return
        for i in prange(M):
            # prange's index is unsigned; make it signed so row selection stays integer.
            _advance(np.int64(i), x, rudder, command, tab, ext, has_ext, rate_limited, h,
                     substeps, x_out, r_out)


# ------------------------------------------------------------------------- the front
# params -> {batch_shape: PackedPlant}; entries vanish with their params object.
_PACK_CACHE: weakref.WeakKeyDictionary = weakref.WeakKeyDictionary()
_NO_EXTERNAL = np.zeros((1, 3))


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
    x, rudder, command, params, dt, substeps, t, external
        As :func:`~.integrate.step`: state ``(..., 6)``, actual rudder [rad] and rudder
        command [rad] broadcastable to ``x.shape[:-1]``, coefficients broadcastable to
        it, control step [s] (> 0), sub-steps (>= 1), time [s] (unused: the plant is
        time invariant), optional body-frame force ``[X, Z, M]`` ``(..., 3)``.
    current
        Optional earth-frame water velocity ``(..., 2)``.  The compiled kernel
        models still water only, so a current always takes the numpy path.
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
    if backend not in _BACKENDS:
        raise ValueError(f"backend: expected one of {_BACKENDS}, got {backend!r}")
    if backend == "numba" and not NUMBA_AVAILABLE:
        raise ImportError(_INSTALL_HINT)
    if backend == "numpy" or not NUMBA_AVAILABLE or current is not None:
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
    x_out = np.empty((m, 6))
    r_out = np.empty(m)
    use_parallel = m >= PARALLEL_THRESHOLD if parallel is None else bool(parallel)
    kernel = _step_parallel if use_parallel else _step_serial
    kernel(xf, rf, cmd, packed.table, ef, has_ext, packed.rate_limited,
           float(dt / substeps), int(substeps), x_out, r_out)
    return x_out.reshape(x.shape), r_out.reshape(batch_shape)


def warmup(parallel: bool = True) -> float:
    """Compile (or load from the on-disk cache) the kernels; returns the seconds taken.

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
        fast_step(x, np.zeros(1), np.zeros(1), params, 0.1, 1, backend="numba",
                  parallel=use_parallel)
    return time.perf_counter() - start
