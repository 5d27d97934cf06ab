"""The fault-free control step of :class:`~.core.FleetCore` fused into one numba call.

:class:`FusedStep` does, for all B worlds at once and in one compiled call, what
``FleetCore.step`` does on its numpy path when no fault is configured: clip the
actions, advance the plant (``substeps`` x actuator + RK4: the vehicle step of
:mod:`auv_coord_env.dynamics.kernel`), ideal delivery
(:meth:`~auv_coord_env.comms.SlotTable.deliver`), the observation, the coordinated
errors (``graph.neighbour_average`` over the edge list, O(edges)), termination and the
reward - the task of :mod:`.task`, whose indices, codes and cost function the
kernels take from that module (numba compiles its module-level integers as
constants).  The numpy path of ``FleetCore`` stays the reference:
``tests/test_fast_path.py`` checks that both give the same observations, rewards,
flags and infos (to 1e-12; on x86-64 they are equal except for the last bits of the
neighbour sums, which numpy evaluates with BLAS for N <= 64).

Why: on the ideal path the numpy core spends ~60 numpy calls per step (~1 us each
whatever the array size), so one world of 3 vehicles ran at ~1,700 steps/s; the
physics itself is ~1 us of that.  See ``benchmarks/PROFILING.md``.

The state (x, rudder, message, steps) is advanced in place; the outputs are written
into arrays allocated fresh for every step (the shells hand them to the user, who
may keep them), the arrays of a :class:`~.results.StepResult`.

numba is optional (the ``fast`` extra).  Without it ``NUMBA_AVAILABLE`` is False and
``FleetCore`` takes its numpy path; ``backend="numpy"`` forces that path with numba
installed.  The kernels are compiled on first use and cached on disk (``cache=True``;
numba's cache does not notice a change of :mod:`.task` alone - a changed constant
there needs the cache cleared, which the backend-equality tests would catch);
:func:`warmup` compiles (or loads) them and returns the seconds.  Nothing here
imports gymnasium or pettingzoo.
"""

from __future__ import annotations

import math

import numpy as np

from ..comms import SlotTable
from ..dynamics import equations as _equations
from ..dynamics import kernel as _plant_kernel
from ..dynamics.equations import z_rate
from ..dynamics.kernel import BACKENDS, NUMBA_AVAILABLE, PARALLEL_THRESHOLD, pack, warmup
from ..dynamics.plant import THETA, PlantCoefficients, Q, U, W, Z
from ..graph import EdgeList
from . import task as T
from .results import StepResult

__all__ = ["BACKENDS", "FusedStep", "resolve_backend", "warmup"]

# ``BACKENDS`` (the values of ``FleetCore(backend=...)``: ``"auto"``, numba when
# installed and no fault is configured; ``"numba"``; ``"numpy"``) and ``warmup`` (which
# also compiles the kernels here, registered below) live in dynamics.kernel.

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

# The task's constants as the kernels read them (module globals: compile-time constants).
_OBS_START = T.OBS_SLOTS_START
_SLOT_BASE = T.SLOT_MESSAGE
_ROWS = len(T.RESULT_ROWS)
_NONE, _MAX_PITCH, _MAX_DEPTH, _SURFACE, _NON_FINITE = (
    int(T.Termination.NONE), int(T.Termination.MAX_PITCH), int(T.Termination.MAX_DEPTH),
    int(T.Termination.SURFACE), int(T.Termination.NON_FINITE))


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
    """The constants of one fault-free fleet task, packed for the kernels.

    Parameters
    ----------
    plant
        The plant coefficients (one model, or one per vehicle / world and vehicle).
    slots
        The ideal slot table of the graph.
    edges
        The graph's edge list (:attr:`~auv_coord_env.graph.CommGraph.edges`).
    leader_connected, rudder_limit
        Per vehicle (N,): the "hears v0" flag and the rudder limit [rad].
    schedule
        (2, E + 1): z_d [m] and dz_d/dt [m/s] at every step index 0..E.
    params
        The task's limits, scales and weights.
    dt, substeps
        Control step [s] and RK4 steps per control step.
    n_worlds
        B.
    parallel
        None chooses the ``prange``-over-worlds kernel from ``B * N >=
        PARALLEL_THRESHOLD`` vehicles (as the plant kernel), a bool forces it.

    The state arrays are passed per call.
    """

    def __init__(self, *, plant: PlantCoefficients, slots: SlotTable, edges: EdgeList,
                 leader_connected: np.ndarray, rudder_limit: np.ndarray,
                 schedule: np.ndarray, params: T.TaskParams, dt: float, substeps: int,
                 n_worlds: int, message_dim: int, parallel: bool | None = None,
                 memory: int = 0) -> None:
        if not NUMBA_AVAILABLE:  # pragma: no cover - guarded by resolve_backend
            raise ImportError("FusedStep needs numba")
        N = slots.source.shape[0]
        B = int(n_worlds)
        self.n_worlds, self.n_vehicles = B, N
        # with ``memory`` the last observation column is left to the core (it keeps the
        # integral; FleetCore._step_memory), as is the reward when ``params.extended``
        self.obs_dim = T.ObservationLayout(slots.n_slots, message_dim, memory).obs_dim
        self.params = plant
        self._packed = pack(plant, (B, N))
        self.src = np.ascontiguousarray(slots.source, dtype=np.int64)  # (N, K), -1 padding
        self.slot_weight = np.ascontiguousarray(slots.weight, dtype=np.float64)  # (N, K)
        # per vehicle: a_i0, "hears v0" flag, rudder limit
        self.vehicle = np.ascontiguousarray(np.stack([
            np.broadcast_to(slots.leader_weight, (N,)),
            np.broadcast_to(leader_connected, (N,)),
            np.broadcast_to(rudder_limit, (N,)),
        ]), dtype=np.float64)
        # the graph's edges j -> i, sorted by receiver (CSR); node 0 is v0
        src, dst, weight = edges
        self.edge_src = np.ascontiguousarray(src, dtype=np.int64)
        self.edge_weight = np.ascontiguousarray(weight, dtype=np.float64)
        self.edge_start = np.ascontiguousarray(
            np.searchsorted(dst, np.arange(1, N + 2)), dtype=np.int64)
        self.schedule = np.ascontiguousarray(schedule, dtype=np.float64)  # (2, E + 1)
        episode_steps = self.schedule.shape[1] - 1
        w = params.weights
        fpar = np.array([
            dt / substeps, dt, w.depth, w.pitch, w.effort, w.termination, params.team,
            params.depth_error_scale, params.pitch_error_scale, params.max_depth,
            params.max_pitch,
        ], dtype=np.float64)
        ipar = np.array([substeps, episode_steps, int(self._packed.rate_limited), 0, 1],
                        dtype=np.int64)
        self._pack(fpar, ipar)
        self._shapes = ((B, N, self.obs_dim), (_ROWS, B, N), (2, B), B)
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

    @property
    def kernel_name(self) -> str:
        """``"parallel"`` or ``"serial"``: the kernel the current setting binds."""
        return "parallel" if self._use_parallel else "serial"

    def step(self, x: np.ndarray, rudder: np.ndarray, message: np.ndarray, steps: np.ndarray,
             actions: np.ndarray, params: PlantCoefficients, check_finite: bool
             ) -> tuple[StepResult, int]:
        """One control step of every world, the state updated **in place**.

        ``x`` (B, N, 6), ``rudder`` (B, N), ``message`` (B, N, M) float64 and ``steps``
        (B,) int64, all C-contiguous: the core's state, advanced in place (as
        ``FleetCore.step`` advances it); ``actions`` (B, N, 1 + M) float64, C order
        (clipped here); ``params`` the core's current plant coefficients (repacked if
        they changed).  Returns the :class:`StepResult` (fresh arrays) and the number
        of vehicles with a non-finite action.  With ``check_finite`` and such an action
        nothing is changed (the result is then meaningless); without, the step treats
        them as numpy does (the state turns non-finite).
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
        return StepResult(obs, table, clock, reason, done), n_bad

    def observe(self, x: np.ndarray, message: np.ndarray, steps: np.ndarray) -> StepResult:
        """The neutral result of the current state (no side effects): what
        ``FleetCore.snapshot`` computes."""
        B, N = self.n_worlds, self.n_vehicles
        obs = np.empty((B, N, self.obs_dim))
        errors = np.empty((2, B, N))
        clock = np.empty((2, B))
        _observe_all(x, message, steps, self._fconst, self._iconst, obs, errors, clock)
        return StepResult.neutral(obs, errors, clock)

    def observe_into(self, x: np.ndarray, message: np.ndarray, steps: np.ndarray,
                     worlds: np.ndarray, result: StepResult) -> None:
        """Autoreset: the worlds ``worlds`` (int indices) of ``result`` take the
        observation, errors and clock of the current state and a neutral outcome, in
        place (the other worlds are not observed)."""
        idx = np.ascontiguousarray(worlds, dtype=np.int64)
        table = result.table
        _observe_some(x, message, steps, idx, self._fconst, self._iconst, result.obs,
                      table[T.ROW_Z_TILDE], table[T.ROW_PITCH_ERROR], result.clock[0],
                      result.clock[1])
        table[:T.ROWS_OUTCOME_END, idx] = 0.0
        result.done[:, idx] = False
        result.reason[idx] = 0


# ------------------------------------------------------------------------ the kernels
if NUMBA_AVAILABLE:
    from numba import njit, prange

    _advance = _plant_kernel.advance_vehicle  # the plant's vehicle step (one definition)
    _advance_chunk = _plant_kernel.advance_chunk  # ... and its chunked form
    _CHUNK = _plant_kernel.CHUNK
    _CHUNK_MIN = _plant_kernel.CHUNK_MIN
    _cost = njit(cache=True, inline="always")(T.saturating_cost)  # the task's cost, jitted

    @njit(cache=True, inline="always")
    def _finite0(v):  # pragma: no cover
        """``np.nan_to_num(v, nan=0, posinf=0, neginf=0)`` for one float."""
        return v if math.isfinite(v) else 0.0

    @njit(cache=True, inline="always")
    def _observe_world(b, x, message, zd, zd_rate, src, slot_weight, vehicle, edge_src,
                       edge_weight, edge_start, obs, errors, dr):  # pragma: no cover
        """World ``b``: observation, z_tilde and pitch error of the state ``x``.

        ``x`` is the flat state (B * N, 6); ``errors`` (2, B, N) receives z_tilde and
        the pitch error.  Mirrors ``SlotTable.deliver`` + ``ObservationLayout.encode``
        (padding slots are +0.0) and ``graph.neighbour_average``.  ``dr`` is scratch of
        length N (the depth rates, eq. (8)).  No array views are made per world or
        vehicle: at B = 1024 worlds of 3 they cost more than the arithmetic.
        """
        N = obs.shape[1]
        i0 = b * N
        K = src.shape[1]
        M = message.shape[2]
        S = _SLOT_BASE + M
        for j in range(N):
            th = x[i0 + j, THETA]
            dr[j] = z_rate(x[i0 + j, U], x[i0 + j, W], math.sin(th), math.cos(th))
        for j in range(N):
            i = i0 + j
            obs[b, j, T.OBS_DEPTH] = _finite0(x[i, Z])
            obs[b, j, T.OBS_PITCH] = _finite0(x[i, THETA])
            obs[b, j, T.OBS_PITCH_RATE] = _finite0(x[i, Q])
            obs[b, j, T.OBS_HEAVE] = _finite0(x[i, W])
            obs[b, j, T.OBS_SURGE] = _finite0(x[i, U])
            lw = vehicle[0, j]
            obs[b, j, T.OBS_LEADER_CONNECTED] = vehicle[1, j]
            obs[b, j, T.OBS_LEADER_WEIGHT] = lw
            if lw > 0.0:
                obs[b, j, T.OBS_DESIRED_DEPTH] = _finite0(zd)
                obs[b, j, T.OBS_DESIRED_DEPTH_RATE] = _finite0(zd_rate)
            else:
                obs[b, j, T.OBS_DESIRED_DEPTH] = 0.0
                obs[b, j, T.OBS_DESIRED_DEPTH_RATE] = 0.0
            for k in range(K):
                s = src[j, k]
                base = _OBS_START + k * S
                obs[b, j, base + T.SLOT_WEIGHT] = slot_weight[j, k]
                obs[b, j, base + T.SLOT_AGE] = 0.0
                if s >= 0:
                    obs[b, j, base + T.SLOT_VALID] = 1.0
                    obs[b, j, base + T.SLOT_DEPTH] = _finite0(x[i0 + s, Z])
                    obs[b, j, base + T.SLOT_DEPTH_RATE] = _finite0(dr[s])
                    obs[b, j, base + T.SLOT_PITCH] = _finite0(x[i0 + s, THETA])
                    obs[b, j, base + T.SLOT_PITCH_RATE] = _finite0(x[i0 + s, Q])
                    for m in range(M):
                        obs[b, j, base + T.SLOT_MESSAGE + m] = _finite0(message[b, s, m])
                else:  # padding: exactly +0.0, nothing of another vehicle leaks
                    obs[b, j, base + T.SLOT_VALID] = 0.0
                    for f in range(T.SLOT_DEPTH, S):
                        obs[b, j, base + f] = 0.0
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
                    cz = x[i0 + s - 1, Z] * w
                    ct = x[i0 + s - 1, THETA] * w
                if e == edge_start[j]:
                    z_ref = cz
                    th_ref = ct
                else:
                    z_ref += cz
                    th_ref += ct
            errors[0, b, j] = x[i0 + j, Z] - z_ref
            errors[1, b, j] = x[i0 + j, THETA] - th_ref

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
            if a0 < -1.0:
                a0 = -1.0
            if a0 > 1.0:
                a0 = 1.0
            command[i0 + j] = a0 * vehicle[2, j]
            for m in range(M):
                v = actions[b, j, 1 + m]
                if v < -1.0:
                    v = -1.0
                if v > 1.0:
                    v = 1.0
                msg_out[b, j, m] = v

    @njit(cache=True, inline="always")
    def _clock_and_observe_world(b, steps, src, slot_weight, vehicle, edge_src, edge_weight,
                                 edge_start, schedule, fpar, ipar, xo, msg_out, obs, table,
                                 clock, dr):  # pragma: no cover
        """World ``b`` after the plant: its step count, clock, observation and coordinated
        errors (rows ROW_Z_TILDE, ROW_PITCH_ERROR of ``table``).  ``xo`` the flat new
        states (B * N, 6)."""
        k = steps[b] + 1
        steps[b] = k
        k = min(k, ipar[_I_EPISODE])  # a finished world may be stepped once
        zd = schedule[0, k]
        clock[0, b] = steps[b] * fpar[_F_DT]
        clock[1, b] = zd
        _observe_world(b, xo, msg_out, zd, schedule[1, k], src, slot_weight, vehicle,
                       edge_src, edge_weight, edge_start, obs, table[T.ROW_Z_TILDE:], dr)

    @njit(cache=True, inline="always")
    def _outcome_world(b, steps, vehicle, fpar, ipar, xo, ro, table, reason,
                       done):  # pragma: no cover
        """World ``b`` after :func:`_clock_and_observe_world`: termination and reward
        (:func:`.task.termination_codes`, :func:`.task.write_rewards`).  ``ro`` the flat
        new rudders (B * N,).

        Kept out of the observation's loop over worlds: one loop doing both ran the
        observation ~3.5x slower at B = 1,024 (275 -> 95 us for both parts, measured;
        LLVM optimises the two smaller loop bodies better)."""
        N = table.shape[2]
        i0 = b * N
        E = ipar[_I_EPISODE]
        code = _NONE  # the largest code that holds
        for j in range(N):
            i = i0 + j
            if abs(xo[i, THETA]) > fpar[_F_MAXP]:
                code = max(code, _MAX_PITCH)
            z = xo[i, Z]
            if z > fpar[_F_MAXD]:
                code = max(code, _MAX_DEPTH)
            if z < 0.0:
                code = max(code, _SURFACE)
            for c in range(6):
                if not math.isfinite(xo[i, c]):
                    code = _NON_FINITE
        reason[b] = code
        terminated = code != _NONE
        done[0, b] = terminated
        done[1, b] = (steps[b] >= E) and not terminated
        wd = -fpar[_F_WD]
        wp = -fpar[_F_WP]
        we = -fpar[_F_WE]
        wt = -fpar[_F_WT] * (1.0 if terminated else 0.0) + 0.0
        ds = fpar[_F_DSCALE]
        ps = fpar[_F_PSCALE]
        total = 0.0
        for j in range(N):
            v = table[T.ROW_Z_TILDE, b, j] / ds
            cz = _cost(v * v)
            v = table[T.ROW_PITCH_ERROR, b, j] / ps
            cp = _cost(v * v)
            v = ro[i0 + j] / vehicle[2, j]
            v = v * v
            if not v <= 1.0:  # np.fmin(v, 1): a NaN rudder costs 1 (write_rewards)
                v = 1.0
            td = wd * cz + 0.0
            tp = wp * cp + 0.0
            te = we * v + 0.0
            table[T.ROW_TERM_DEPTH, b, j] = td
            table[T.ROW_TERM_PITCH, b, j] = tp
            table[T.ROW_TERM_EFFORT, b, j] = te
            table[T.ROW_TERM_TERMINATION, b, j] = wt
            # the band reward's terms: computed by the core (task.write_rewards) when on
            table[T.ROW_TERM_TEAM_DEPTH, b, j] = 0.0
            table[T.ROW_TERM_RUDDER_RATE, b, j] = 0.0
            ind = td + tp + te + wt
            table[T.ROW_INDIVIDUAL, b, j] = ind
            total += ind
        team = fpar[_F_TEAM]
        if team == 0.0:
            for j in range(N):
                table[T.ROW_REWARD, b, j] = table[T.ROW_INDIVIDUAL, b, j]
        else:
            mean = total / N
            for j in range(N):
                table[T.ROW_REWARD, b, j] = ((1.0 - team) * table[T.ROW_INDIVIDUAL, b, j]
                                             + team * mean)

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
            no_cur = np.zeros((1, 2))
            for i in range(n):
                _advance(i, xf, rf, command, tab, no_ext, False, no_cur, False, rate_limited,
                         h, substeps, xf, rf)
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
            no_cur = np.zeros((1, 2))
            for i in prange(n):
                _advance(np.int64(i), xf, rf, command, tab, no_ext, False, no_cur, False,
                         rate_limited, h, substeps, xf, rf)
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


def _warm_fused(parallel: bool) -> None:
    """Compile (or load from numba's on-disk cache) the fused kernels on a small task;
    registered with :func:`~auv_coord_env.dynamics.kernel.warmup` (re-exported here)."""
    from ..dynamics.plant import coefficients, level_flight_state
    from ..dynamics.vehicle import PAPER_AUV
    from ..graph import figure1

    graph = figure1()
    B, N, M = 2, graph.n_vehicles, 2
    params = T.TaskParams(max_depth=100.0, max_pitch=1.0, depth_error_scale=5.0,
                          pitch_error_scale=0.05, weights=T.RewardWeights(), team=0.0)
    plant = coefficients(PAPER_AUV)
    fused = FusedStep(plant=plant, slots=SlotTable.from_graph(graph), edges=graph.edges,
                      leader_connected=graph.leader_connected.astype(float),
                      rudder_limit=np.full(N, PAPER_AUV.rudder_limit),
                      schedule=np.full((2, 3), 20.0), params=params, dt=0.05, substeps=2,
                      n_worlds=B, message_dim=M)
    x = level_flight_state((B, N), PAPER_AUV.cruise_speed, 10.0)
    state = (np.zeros((B, N)), np.zeros((B, N, M)), np.zeros(B, dtype=np.int64))
    fused.observe(x, state[1], state[2])
    for use_parallel in (False, True) if parallel else (False,):
        fused.parallel = use_parallel
        fused.step(x, *state, np.zeros((B, N, 1 + M)), plant, True)


if NUMBA_AVAILABLE:
    _plant_kernel.register_warmup(_warm_fused)
    # The fused kernels inline the plant kernel, its equations and the task's constants
    # and cost (other files): their sources are part of the cache stamp.
    for _disp in (_fused_serial, _fused_parallel, _observe_all, _observe_some):
        _plant_kernel.cache_depends_on(_disp, _plant_kernel, _equations, T)
