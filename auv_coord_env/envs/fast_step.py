"""The fault-free control step of :class:`~.core.FleetCore` fused into one numba call.

:class:`FusedStep` does, for all B worlds at once and in one compiled call, what
``FleetCore.step`` does on its ideal path (no fault configured): clip the
actions, advance the plant (``substeps`` x actuator + RK4, the arithmetic of
:mod:`auv_coord_env.dynamics.kernel`, itself bit-identical to
:func:`~auv_coord_env.dynamics.integrate.step`), ideal delivery
(:meth:`~auv_coord_env.comms.SlotTable.deliver`), the observation
(:meth:`FleetCore._encode`), the coordinated errors (``graph.neighbour_average``
over the edge list, O(edges)), termination and the reward.  The numpy path of
``FleetCore`` stays the reference: ``tests/test_fast_path.py`` checks that both
give the same observations, rewards, flags and infos (to 1e-12; on x86-64 they are
equal except for the last bits of the neighbour sums, which numpy evaluates with
BLAS for N <= 64).

Why: on the ideal path the numpy core spends ~60 numpy calls per step (~1 us each
whatever the array size), so one world of 3 vehicles ran at ~1,700 steps/s; the
physics itself is ~1 us of that.  See ``benchmarks/RESULTS.md`` (profiling notes).

The state (x, rudder, message, steps) is advanced in place; the outputs are written
into arrays allocated fresh for every step (the shells hand them to the user, who
may keep them); see :class:`PackedStep` for the layout.

numba is optional (the ``fast`` extra).  Without it :data:`NUMBA_AVAILABLE` is
False and ``FleetCore`` takes its numpy path; ``backend="numpy"`` forces that path
with numba installed.  The kernels are compiled on first use and cached on disk
(``cache=True``); :func:`warmup` compiles (or loads) them and returns the seconds.
Nothing here imports gymnasium or pettingzoo.
"""

from __future__ import annotations

import math
import time
from typing import TYPE_CHECKING, NamedTuple

import numpy as np

from ..dynamics import kernel as _plant_kernel
from ..dynamics.kernel import NUMBA_AVAILABLE, PARALLEL_THRESHOLD, pack
from .config import REWARD_TERMS

if TYPE_CHECKING:  # pragma: no cover
    from .core import FleetCore

__all__ = [
    "BACKENDS",
    "NUMBA_AVAILABLE",
    "OUT_ROWS",
    "FusedStep",
    "PackedStep",
    "resolve_backend",
    "warmup",
]

#: Values of ``FleetCore(backend=...)``: ``"auto"`` (numba when installed and no
#: fault is configured), ``"numba"`` (ImportError without numba) or ``"numpy"``.
BACKENDS = ("auto", "numba", "numpy")

#: Rows of :attr:`PackedStep.table`, each (B, N): the reward after team mixing, the
#: individual reward, the signed weighted reward terms (``REWARD_TERMS`` order) and
#: the coordinated errors of the true states.
OUT_ROWS: tuple[str, ...] = ("reward", "individual", *REWARD_TERMS, "z_tilde", "pitch_error")
_REWARD, _INDIVIDUAL, _T_DEPTH, _T_PITCH, _T_EFFORT, _T_TERM, _ZT, _PE = range(len(OUT_ROWS))

# Positions in the float parameter vector ``fpar`` and the int vector ``ipar``
# (one array each, so that the compiled call takes few arguments: numba's
# dispatcher costs ~70 ns per argument).
(_F_H, _F_DT, _F_WD, _F_WP, _F_WE, _F_WT, _F_TEAM, _F_DSCALE, _F_PSCALE, _F_MAXD,
 _F_MAXP) = range(11)
_I_SUBSTEPS, _I_EPISODE, _I_RATE_LIMITED, _I_PARALLEL, _I_CHECK = range(5)

# The constant arrays, packed into one float vector and one int vector so that the
# compiled call takes 12 arguments instead of 22 (numba's dispatcher unboxes every
# array argument, ~55 ns each; measured 1.75 us for 22 arrays, 0.78 us for 4).  The
# int vector starts with a header of 4 ints per part: start, stop and the 2-D shape
# (rows, columns; -1 for a 1-D part) in the vector that holds it.
_F_PARTS = ("plant_table", "slot_weight", "vehicle", "edge_weight", "schedule", "fpar")
_I_PARTS = ("src", "edge_src", "edge_start", "ipar")
(_P_TAB, _P_SLOT_WEIGHT, _P_VEHICLE, _P_EDGE_WEIGHT, _P_SCHEDULE, _P_FPAR, _P_SRC,
 _P_EDGE_SRC, _P_EDGE_START, _P_IPAR) = range(len(_F_PARTS) + len(_I_PARTS))
_HEADER = 4 * (len(_F_PARTS) + len(_I_PARTS))


def _pack_constants(floats: tuple[np.ndarray, ...], ints: tuple[np.ndarray, ...]
                    ) -> tuple[np.ndarray, np.ndarray]:
    """``(fconst, iconst)``: the arrays ``floats`` (in ``_F_PARTS`` order) and ``ints``
    (``_I_PARTS``) as one float64 and one int64 vector, the header first in ``iconst``."""
    header: list[int] = []
    pos = 0
    for a in floats:
        header += [pos, pos + a.size, *(a.shape if a.ndim == 2 else (-1, -1))]
        pos += a.size
    pos = _HEADER
    for a in ints:
        header += [pos, pos + a.size, *(a.shape if a.ndim == 2 else (-1, -1))]
        pos += a.size
    fconst = np.concatenate([np.ravel(a).astype(np.float64) for a in floats])
    iconst = np.concatenate([np.array(header, dtype=np.int64),
                             *(np.ravel(a).astype(np.int64) for a in ints)])
    return fconst, iconst

# Plant state indices (auv_coord_env.dynamics.plant: U, W, Q, X, Z, THETA).
_U, _W, _Q, _X, _Z, _TH = range(6)


class PackedStep(NamedTuple):
    """Everything one step returns, in a few fresh arrays (no views of each other).

    ``obs`` (B, N, obs_dim); ``table`` (len(OUT_ROWS), B, N) float64, rows named by
    :data:`OUT_ROWS`; ``clock`` (2, B): t [s] and z_d [m]; ``reason`` (B,) int8 code
    into :data:`~.core.TERMINATION_REASONS`; ``done`` (2, B) bool: terminated,
    truncated.
    """

    obs: np.ndarray
    table: np.ndarray
    clock: np.ndarray
    reason: np.ndarray
    done: np.ndarray


def _check_layout(L: object) -> None:
    """The kernels write the observation at fixed indices (``_observe_world``): refuse a
    layout that differs from them (``ObservationLayout`` stays the one definition)."""
    own = ("DEPTH", "PITCH", "PITCH_RATE", "HEAVE", "SURGE", "LEADER_CONNECTED",
           "LEADER_WEIGHT", "DESIRED_DEPTH", "DESIRED_DEPTH_RATE")
    slot = ("SLOT_VALID", "SLOT_WEIGHT", "SLOT_AGE", "SLOT_DEPTH", "SLOT_DEPTH_RATE",
            "SLOT_PITCH", "SLOT_PITCH_RATE", "SLOT_MESSAGE")
    if (tuple(getattr(L, n) for n in own) != tuple(range(9)) or L.SLOTS_START != 9  # type: ignore[attr-defined]
            or tuple(getattr(L, n) for n in slot) != tuple(range(8))
            or L.SLOT_BASE_DIM != 7):  # type: ignore[attr-defined]
        raise RuntimeError("fast_step: ObservationLayout changed; update _observe_world's "
                           "indices (or use backend='numpy')")


def resolve_backend(backend: str, faulty: bool) -> str:
    """``"numba"`` or ``"numpy"``: the path a core with this backend setting takes."""
    if backend not in BACKENDS:
        raise ValueError(f"backend: expected one of {BACKENDS}, got {backend!r}")
    if backend == "numba":
        if not NUMBA_AVAILABLE:
            raise ImportError(
                "backend='numba': numba is not installed (`pip install numba`, or the "
                "package's `fast` extra); use backend='auto' or 'numpy'"
            )
        if faulty:
            raise ValueError("backend='numba': the fused step covers the fault-free env "
                             "only; this config has faults (use 'auto' or 'numpy')")
        return "numba"
    if backend == "numpy" or faulty or not NUMBA_AVAILABLE:
        return "numpy"
    return "numba"


class FusedStep:
    """The constants of one fault-free :class:`~.core.FleetCore`, packed for the kernel.

    Built from the core (its plant, slot table, graph, schedule table, reward
    weights and limits); the core's state arrays are passed per call.
    ``parallel``: None chooses the ``prange``-over-worlds kernel from
    ``B * N >= PARALLEL_THRESHOLD`` vehicles (as the plant kernel), a bool forces it.
    """

    def __init__(self, core: FleetCore, parallel: bool | None = None) -> None:
        if not NUMBA_AVAILABLE:  # pragma: no cover - guarded by resolve_backend
            raise ImportError("FusedStep needs numba")
        _check_layout(core.layout)
        B, N = core.n_worlds, core.n_vehicles
        cfg = core.config
        self.n_worlds, self.n_vehicles = B, N
        self.obs_dim = core.layout.obs_dim
        self.message_dim = core.message_dim
        self.params = core.plant
        self._packed = pack(core.plant, (B, N))
        slots = core.slots
        self.src = np.ascontiguousarray(slots.source, dtype=np.int64)  # (N, K), -1 padding
        self.slot_weight = np.ascontiguousarray(slots.weight, dtype=np.float64)  # (N, K)
        # per vehicle: a_i0, "hears v0" flag, rudder limit
        self.vehicle = np.ascontiguousarray(np.stack([
            np.broadcast_to(slots.leader_weight, (N,)),
            np.broadcast_to(core.leader_connected, (N,)),
            np.broadcast_to(core.rudder_limit, (N,)),
        ]), dtype=np.float64)
        # the base graph's edges j -> i, sorted by receiver (CSR); node 0 is v0
        src, dst, weight = core.graph.edges
        self.edge_src = np.ascontiguousarray(src, dtype=np.int64)
        self.edge_weight = np.ascontiguousarray(weight, dtype=np.float64)
        self.edge_start = np.ascontiguousarray(
            np.searchsorted(dst, np.arange(1, N + 2)), dtype=np.int64)
        self.schedule = np.ascontiguousarray(np.stack([core._zd, core._zd_rate]))  # (2, E+1)
        w = core._w
        fpar = np.array([
            core.dt / core.substeps, core.dt, w["depth"], w["pitch"], w["effort"],
            w["termination"], core._team, cfg.depth_error_scale, cfg.pitch_error_scale,
            cfg.max_depth, cfg.max_pitch,
        ], dtype=np.float64)
        ipar = np.array([core.substeps, core.episode_steps, int(self._packed.rate_limited), 0,
                         1], dtype=np.int64)
        self._pack(fpar, ipar)
        self._shapes = ((B, N, self.obs_dim), (len(OUT_ROWS), B, N), (2, B), B)
        self.parallel = parallel  # binds the kernel

    def _pack(self, fpar: np.ndarray, ipar: np.ndarray) -> None:
        """Pack the constants (:func:`_pack_constants`); ``fpar`` and ``ipar`` become
        views into the packed vectors (so that setting a flag reaches the kernel)."""
        self._fconst, self._iconst = _pack_constants(
            (self._packed.table, self.slot_weight, self.vehicle, self.edge_weight,
             self.schedule, fpar),
            (self.src, self.edge_src, self.edge_start, ipar))
        self._make_views()

    def _make_views(self) -> None:
        h = self._iconst
        self.fpar = self._fconst[h[4 * _P_FPAR]:h[4 * _P_FPAR + 1]]
        self.ipar = self._iconst[h[4 * _P_IPAR]:h[4 * _P_IPAR + 1]]

    def _bind(self) -> None:
        """The kernel for the ``parallel`` setting."""
        self._kernel = _fused_parallel if self._use_parallel else _fused_serial

    def __getstate__(self) -> dict:
        state = self.__dict__.copy()
        del state["_kernel"], state["fpar"], state["ipar"]  # a dispatcher; two views
        return state

    def __setstate__(self, state: dict) -> None:
        self.__dict__.update(state)
        self._make_views()
        self._bind()

    @property
    def parallel(self) -> bool | None:
        """The ``parallel`` setting (None: by size); the kernel choice follows it."""
        return self._parallel

    @parallel.setter
    def parallel(self, value: bool | None) -> None:
        self._parallel = value
        use = self.n_worlds * self.n_vehicles >= PARALLEL_THRESHOLD if value is None else value
        self._use_parallel = bool(use) and self.n_worlds > 1
        self.ipar[_I_PARALLEL] = int(self._use_parallel)
        self._bind()

    def step(self, x: np.ndarray, rudder: np.ndarray, message: np.ndarray, steps: np.ndarray,
             actions: np.ndarray, params: object, check_finite: bool
             ) -> tuple[np.ndarray, np.ndarray, np.ndarray, np.ndarray, np.ndarray, int]:
        """One control step of every world, the state updated **in place**.

        ``x`` (B, N, 6), ``rudder`` (B, N), ``message`` (B, N, M) float64 and ``steps``
        (B,) int64, all C-contiguous: the core's state, advanced in place (as
        ``FleetCore.step`` advances it); ``actions`` (B, N, 1 + M) float64, C order
        (clipped here); ``params`` the core's current plant coefficients (repacked if
        they changed).  Returns the fields of a :class:`PackedStep` (obs, table,
        clock, reason, done; fresh arrays) and the number of vehicles with a
        non-finite action.  With ``check_finite`` and such an action nothing is
        changed (the outputs are then meaningless); without, the step treats them
        as numpy does (the state turns non-finite).
        """
        if params is not self.params:
            self.params, self._packed = params, pack(params, (self.n_worlds, self.n_vehicles))
            self.ipar[_I_RATE_LIMITED] = int(self._packed.rate_limited)
            self._pack(self.fpar.copy(), self.ipar.copy())
        so, st, sc, B = self._shapes
        obs = np.empty(so)
        table = np.empty(st)
        clock = np.empty(sc)
        reason = np.empty(B, dtype=np.int8)
        done = np.empty(sc, dtype=np.bool_)
        # the kernel returns before any change if an action is not finite (_I_CHECK set)
        n_bad = self._kernel(x, rudder, message, actions, steps, self._fconst, self._iconst,
                             obs, table, clock, reason, done)
        if n_bad and not check_finite:  # rare: step with the non-finite actions
            self.ipar[_I_CHECK] = 0
            try:
                self._kernel(x, rudder, message, actions, steps, self._fconst, self._iconst,
                             obs, table, clock, reason, done)
            finally:
                self.ipar[_I_CHECK] = 1
        return obs, table, clock, reason, done, n_bad

    def observe(self, x: np.ndarray, message: np.ndarray, steps: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, np.ndarray]:
        """Observation (B, N, obs_dim), coordinated errors (2, B, N) and clock (2, B) of
        the current state (no side effects): what ``FleetCore.snapshot`` computes."""
        B, N = self.n_worlds, self.n_vehicles
        obs = np.empty((B, N, self.obs_dim))
        errors = np.empty((2, B, N))
        clock = np.empty((2, B))
        _observe_all(x, message, steps, self._fconst, self._iconst, obs, errors, clock)
        return obs, errors, clock

    def observe_into(self, x: np.ndarray, message: np.ndarray, steps: np.ndarray,
                     worlds: np.ndarray, obs: np.ndarray, z_tilde: np.ndarray,
                     pitch_error: np.ndarray, t: np.ndarray, desired_depth: np.ndarray
                     ) -> None:
        """:meth:`observe` for the worlds ``worlds`` (int indices) only, written in place
        into the given (B, N, obs_dim), (B, N), (B, N), (B,), (B,) arrays (an autoreset)."""
        _observe_some(x, message, steps, np.ascontiguousarray(worlds, dtype=np.int64),
                      self._fconst, self._iconst, obs, z_tilde, pitch_error, t, desired_depth)


# ------------------------------------------------------------------------ the kernels
if NUMBA_AVAILABLE:
    from numba import njit, prange

    _advance = _plant_kernel._advance  # the plant's vehicle step (one definition)
    _advance_chunk = _plant_kernel._advance_chunk  # ... and its chunked form
    _CHUNK = _plant_kernel.CHUNK
    _CHUNK_MIN = _plant_kernel.CHUNK_MIN

    @njit(cache=True, inline="always")
    def _finite0(v):  # pragma: no cover
        """``np.nan_to_num(v, nan=0, posinf=0, neginf=0)`` for one float."""
        return v if math.isfinite(v) else 0.0

    @njit(cache=True, inline="always")
    def _observe_world(b, x, message, zd, zd_rate, src, slot_weight, vehicle, edge_src,
                       edge_weight, edge_start, obs, errors, dr):  # pragma: no cover
        """World ``b``: observation, z_tilde and pitch error of the state ``x``.

        ``x`` is the flat state (B * N, 6); ``errors`` (2, B, N) receives z_tilde and
        the pitch error.  Mirrors ``SlotTable.deliver`` + ``FleetCore._encode``
        (padding slots hold ``value * 0.0``, as the numpy mask product) and
        ``graph.neighbour_average``.  ``dr`` is scratch of length N (the depth
        rates, eq. (8)).  No array views are made per world or vehicle: at
        B = 1024 worlds of 3 they cost more than the arithmetic.
        """
        N = obs.shape[1]
        i0 = b * N
        K = src.shape[1]
        M = message.shape[2]
        S = 7 + M
        for j in range(N):
            th = x[i0 + j, _TH]
            dr[j] = -x[i0 + j, _U] * math.sin(th) + x[i0 + j, _W] * math.cos(th)
        for j in range(N):
            i = i0 + j
            obs[b, j, 0] = _finite0(x[i, _Z])
            obs[b, j, 1] = _finite0(x[i, _TH])
            obs[b, j, 2] = _finite0(x[i, _Q])
            obs[b, j, 3] = _finite0(x[i, _W])
            obs[b, j, 4] = _finite0(x[i, _U])
            lw = vehicle[0, j]
            obs[b, j, 5] = vehicle[1, j]
            obs[b, j, 6] = lw
            if lw > 0.0:
                obs[b, j, 7] = _finite0(zd)
                obs[b, j, 8] = _finite0(zd_rate)
            else:
                obs[b, j, 7] = 0.0
                obs[b, j, 8] = 0.0
            for k in range(K):
                s = src[j, k]
                base = 9 + k * S
                if s >= 0:
                    mask = 1.0
                    obs[b, j, base] = 1.0
                else:
                    s = 0
                    mask = 0.0
                    obs[b, j, base] = 0.0
                obs[b, j, base + 1] = slot_weight[j, k]
                obs[b, j, base + 2] = 0.0
                obs[b, j, base + 3] = _finite0(x[i0 + s, _Z] * mask)
                obs[b, j, base + 4] = _finite0(dr[s] * mask)
                obs[b, j, base + 5] = _finite0(x[i0 + s, _TH] * mask)
                obs[b, j, base + 6] = _finite0(x[i0 + s, _Q] * mask)
                for m in range(M):
                    obs[b, j, base + 7 + m] = _finite0(message[b, s, m] * mask)
        # e = theta - A theta (eq. (31)), z_tilde = z - A z (eq. (15)); v0: z_d, pitch 0
        # (every vehicle has an in-edge; summed in edge order from the first term, as
        # the sparse numpy path's reduceat)
        for j in range(N):
            z_ref = 0.0
            th_ref = 0.0
            for e in range(edge_start[j], edge_start[j + 1]):
                s = edge_src[e]
                w = edge_weight[e]
                if s == 0:
                    cz = zd * w
                    ct = 0.0 * w
                else:
                    cz = x[i0 + s - 1, _Z] * w
                    ct = x[i0 + s - 1, _TH] * w
                if e == edge_start[j]:
                    z_ref = cz
                    th_ref = ct
                else:
                    z_ref += cz
                    th_ref += ct
            errors[0, b, j] = x[i0 + j, _Z] - z_ref
            errors[1, b, j] = x[i0 + j, _TH] - th_ref

    @njit(cache=True, inline="always")
    def _unpack(fconst, iconst):  # pragma: no cover
        """The constant arrays of :func:`_pack_constants` as views (no copies), in the order
        tab, src, slot_weight, vehicle, edge_src, edge_weight, edge_start, schedule, fpar,
        ipar."""
        h = iconst
        tab = fconst[h[0]:h[1]].reshape((h[2], h[3]))
        o = 4 * _P_SLOT_WEIGHT
        slot_weight = fconst[h[o]:h[o + 1]].reshape((h[o + 2], h[o + 3]))
        o = 4 * _P_VEHICLE
        vehicle = fconst[h[o]:h[o + 1]].reshape((h[o + 2], h[o + 3]))
        o = 4 * _P_EDGE_WEIGHT
        edge_weight = fconst[h[o]:h[o + 1]]
        o = 4 * _P_SCHEDULE
        schedule = fconst[h[o]:h[o + 1]].reshape((h[o + 2], h[o + 3]))
        o = 4 * _P_FPAR
        fpar = fconst[h[o]:h[o + 1]]
        o = 4 * _P_SRC
        src = iconst[h[o]:h[o + 1]].reshape((h[o + 2], h[o + 3]))
        o = 4 * _P_EDGE_SRC
        edge_src = iconst[h[o]:h[o + 1]]
        o = 4 * _P_EDGE_START
        edge_start = iconst[h[o]:h[o + 1]]
        o = 4 * _P_IPAR
        ipar = iconst[h[o]:h[o + 1]]
        return (tab, src, slot_weight, vehicle, edge_src, edge_weight, edge_start, schedule,
                fpar, ipar)

    @njit(cache=True, inline="always")
    def _count_nonfinite(b, actions):  # pragma: no cover
        """World ``b``: the number of its vehicles with a non-finite action."""
        bad = 0
        for j in range(actions.shape[1]):
            for m in range(actions.shape[2]):
                if not math.isfinite(actions[b, j, m]):
                    bad += 1
                    break
        return bad

    @njit(cache=True, inline="always")
    def _clip_world(b, actions, vehicle, command, msg_out):  # pragma: no cover
        """World ``b``: the clipped actions, as rudder commands (flat, B * N) and messages."""
        N = actions.shape[1]
        M = msg_out.shape[2]
        i0 = b * N
        for j in range(N):
            a0 = actions[b, j, 0]
            # np.clip: explicit comparisons keep NaN
            if a0 < -1.0:  # noqa: PLR1730
                a0 = -1.0
            if a0 > 1.0:  # noqa: PLR1730
                a0 = 1.0
            command[i0 + j] = a0 * vehicle[2, j]
            for m in range(M):
                v = actions[b, j, 1 + m]
                if v < -1.0:  # noqa: PLR1730
                    v = -1.0
                if v > 1.0:  # noqa: PLR1730
                    v = 1.0
                msg_out[b, j, m] = v

    @njit(cache=True, inline="always")
    def _clock_and_observe_world(b, steps, src, slot_weight, vehicle, edge_src, edge_weight,
                                 edge_start, schedule, fpar, ipar, xo, msg_out, obs, table,
                                 clock, dr):  # pragma: no cover
        """World ``b`` after the plant: its step count, clock, observation and coordinated
        errors (rows _ZT, _PE of ``table``).  ``xo`` the flat new states (B * N, 6)."""
        k = steps[b] + 1
        steps[b] = k
        k = min(k, ipar[_I_EPISODE])  # a finished world may be stepped once
        zd = schedule[0, k]
        clock[0, b] = steps[b] * fpar[_F_DT]
        clock[1, b] = zd
        _observe_world(b, xo, msg_out, zd, schedule[1, k], src, slot_weight, vehicle,
                       edge_src, edge_weight, edge_start, obs, table[_ZT:], dr)

    @njit(cache=True, inline="always")
    def _outcome_world(b, steps, vehicle, fpar, ipar, xo, ro, table, reason,
                       done):  # pragma: no cover
        """World ``b`` after :func:`_clock_and_observe_world`: termination and reward (see
        ``FleetCore.step``).  ``ro`` the flat new rudders (B * N,).

        Kept out of the observation's loop over worlds: one loop doing both ran the
        observation ~3.5x slower at B = 1,024 (275 -> 95 us for both parts, measured;
        LLVM optimises the two smaller loop bodies better)."""
        N = table.shape[2]
        i0 = b * N
        E = ipar[_I_EPISODE]
        # termination (codes of core.TERMINATION_REASONS, the largest wins)
        code = 0
        for j in range(N):
            i = i0 + j
            if abs(xo[i, _TH]) > fpar[_F_MAXP]:
                code = max(code, 1)
            z = xo[i, _Z]
            if z > fpar[_F_MAXD]:
                code = max(code, 2)
            if z < 0.0:
                code = max(code, 3)
            for c in range(6):
                if not math.isfinite(xo[i, c]):
                    code = 4
        reason[b] = code
        terminated = code != 0
        done[0, b] = terminated
        done[1, b] = (steps[b] >= E) and not terminated
        # reward: -w c(y) per term, c(y) = y / (1 + y) as 1 - 1 / (1 + y), fmin(., 1)
        wd = -fpar[_F_WD]
        wp = -fpar[_F_WP]
        we = -fpar[_F_WE]
        wt = -fpar[_F_WT] * (1.0 if terminated else 0.0) + 0.0
        ds = fpar[_F_DSCALE]
        ps = fpar[_F_PSCALE]
        total = 0.0
        for j in range(N):
            v = table[_ZT, b, j] / ds
            cz = 1.0 - 1.0 / (1.0 + v * v)
            if not cz < 1.0:  # fmin(cz, 1): NaN -> 1
                cz = 1.0
            v = table[_PE, b, j] / ps
            cp = 1.0 - 1.0 / (1.0 + v * v)
            if not cp < 1.0:
                cp = 1.0
            v = ro[i0 + j] / vehicle[2, j]
            td = wd * cz + 0.0
            tp = wp * cp + 0.0
            te = we * (v * v) + 0.0
            table[_T_DEPTH, b, j] = td
            table[_T_PITCH, b, j] = tp
            table[_T_EFFORT, b, j] = te
            table[_T_TERM, b, j] = wt
            ind = td + tp + te + wt
            table[_INDIVIDUAL, b, j] = ind
            total += ind
        team = fpar[_F_TEAM]
        if team == 0.0:
            for j in range(N):
                table[_REWARD, b, j] = table[_INDIVIDUAL, b, j]
        else:
            mean = total / N
            for j in range(N):
                table[_REWARD, b, j] = (1.0 - team) * table[_INDIVIDUAL, b, j] + team * mean

    # The step kernels advance x, rudder and message in place: every vehicle's (or
    # chunk's) state is read before it is written, and a world's observation reads the
    # new states only.  With ipar[_I_CHECK] set they return the number of non-finite
    # actions before changing anything.
    @njit(cache=True)
    def _fused_serial(x, rudder, message, actions, steps, fconst, iconst, obs, table, clock,
                      reason, done):  # pragma: no cover
        (tab, src, slot_weight, vehicle, edge_src, edge_weight, edge_start, schedule, fpar,
         ipar) = _unpack(fconst, iconst)
        B, N = x.shape[0], x.shape[1]
        n_bad = 0
        for b in range(B):
            n_bad += _count_nonfinite(b, actions)
        if n_bad and ipar[_I_CHECK] != 0:
            return n_bad
        command = np.empty(B * N)
        dr = np.empty(N)
        xf, rf = x.reshape((-1, 6)), rudder.reshape(-1)
        for b in range(B):
            _clip_world(b, actions, vehicle, command, message)
        h = fpar[_F_H]
        substeps = ipar[_I_SUBSTEPS]
        rate_limited = ipar[_I_RATE_LIMITED] != 0
        n = B * N
        # one vehicle model and enough vehicles: the chunked (SIMD) plant kernel (for a
        # few vehicles its scratch allocations cost more than it saves)
        if tab.shape[0] == 1 and n >= _CHUNK_MIN:
            for start in range(0, n, _CHUNK):
                _advance_chunk(start, min(_CHUNK, n - start), xf, rf, command, tab,
                               rate_limited, h, substeps, xf, rf)
        else:
            no_ext = np.zeros((1, 3))
            for i in range(n):
                _advance(i, xf, rf, command, tab, no_ext, False, rate_limited, h, substeps,
                         xf, rf)
        for b in range(B):
            _clock_and_observe_world(b, steps, src, slot_weight, vehicle, edge_src,
                                     edge_weight, edge_start, schedule, fpar, ipar, xf,
                                     message, obs, table, clock, dr)
        for b in range(B):
            _outcome_world(b, steps, vehicle, fpar, ipar, xf, rf, table, reason, done)
        return n_bad

    @njit(cache=True, parallel=True)
    def _fused_parallel(x, rudder, message, actions, steps, fconst, iconst, obs, table, clock,
                        reason, done):  # pragma: no cover
        (tab, src, slot_weight, vehicle, edge_src, edge_weight, edge_start, schedule, fpar,
         ipar) = _unpack(fconst, iconst)
        B, N = x.shape[0], x.shape[1]
        n_bad = 0
        for bb in prange(B):
            n_bad += _count_nonfinite(np.int64(bb), actions)
        if n_bad and ipar[_I_CHECK] != 0:
            return n_bad
        command = np.empty(B * N)
        dr = np.empty((B, N))
        xf, rf = x.reshape((-1, 6)), rudder.reshape(-1)
        for bb in prange(B):
            _clip_world(np.int64(bb), actions, vehicle, command, message)
        h = fpar[_F_H]
        substeps = ipar[_I_SUBSTEPS]
        rate_limited = ipar[_I_RATE_LIMITED] != 0
        n = B * N
        if tab.shape[0] == 1 and n >= _CHUNK_MIN:
            for c in prange((n + _CHUNK - 1) // _CHUNK):
                start = np.int64(c) * _CHUNK
                _advance_chunk(start, min(_CHUNK, n - start), xf, rf, command, tab,
                               rate_limited, h, substeps, xf, rf)
        else:
            no_ext = np.zeros((1, 3))
            for i in prange(n):
                _advance(np.int64(i), xf, rf, command, tab, no_ext, False, rate_limited, h,
                         substeps, xf, rf)
        for bb in prange(B):
            b = np.int64(bb)  # prange's index is unsigned
            _clock_and_observe_world(b, steps, src, slot_weight, vehicle, edge_src,
                                     edge_weight, edge_start, schedule, fpar, ipar, xf,
                                     message, obs, table, clock, dr[b])
        for bb in prange(B):
            _outcome_world(np.int64(bb), steps, vehicle, fpar, ipar, xf, rf, table, reason,
                           done)
        return n_bad

    @njit(cache=True)
    def _observe_all(x, message, steps, fconst, iconst, obs, errors, clock):  # pragma: no cover
        (_tab, src, slot_weight, vehicle, edge_src, edge_weight, edge_start, schedule, fpar,
         ipar) = _unpack(fconst, iconst)
        B = x.shape[0]
        E = ipar[_I_EPISODE]
        dr = np.empty(x.shape[1])
        xf = x.reshape((-1, 6))
        for b in range(B):
            k = min(steps[b], E)
            zd = schedule[0, k]
            clock[0, b] = steps[b] * fpar[_F_DT]
            clock[1, b] = zd
            _observe_world(b, xf, message, zd, schedule[1, k], src, slot_weight, vehicle,
                           edge_src, edge_weight, edge_start, obs, errors, dr)

    @njit(cache=True)
    def _observe_some(x, message, steps, worlds, fconst, iconst, obs, z_tilde, pitch_error, t,
                      desired_depth):  # pragma: no cover
        (_tab, src, slot_weight, vehicle, edge_src, edge_weight, edge_start, schedule, fpar,
         ipar) = _unpack(fconst, iconst)
        E = ipar[_I_EPISODE]
        N = x.shape[1]
        dr = np.empty(N)
        errors = np.empty((2, 1, N))
        world_obs = np.empty((1, N, obs.shape[2]))
        xf = x.reshape((-1, 6))
        for b in worlds:
            k = min(steps[b], E)
            zd = schedule[0, k]
            t[b] = steps[b] * fpar[_F_DT]
            desired_depth[b] = zd
            # world b's rows of x / message as world 0 of one-world views
            _observe_world(0, xf[b * N:(b + 1) * N], message[b:b + 1], zd, schedule[1, k],
                           src, slot_weight, vehicle, edge_src, edge_weight, edge_start,
                           world_obs, errors, dr)
            obs[b] = world_obs[0]
            z_tilde[b] = errors[0, 0]
            pitch_error[b] = errors[1, 0]


def warmup(parallel: bool = False) -> float:
    """Compile (or load from numba's on-disk cache) the fused kernels; seconds taken.

    Raises ImportError without numba.  ``parallel`` also compiles the prange kernel.
    """
    if not NUMBA_AVAILABLE:
        raise ImportError("numba is not installed")
    from .config import EnvConfig
    from .core import FleetCore

    start = time.perf_counter()
    core = FleetCore(EnvConfig.from_kwargs(preset="paper"), n_worlds=2, backend="numba")
    core.reset(None)
    for use_parallel in (False, True) if parallel else (False,):
        core._fused.parallel = use_parallel  # type: ignore[union-attr]
        core.step(np.zeros((2, core.n_vehicles, core.action_dim)))
    return time.perf_counter() - start
