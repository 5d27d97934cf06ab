"""The batched world shared by every environment shell (pure numpy).

:class:`FleetCore` holds B independent worlds of N vehicles each and advances
them all at once: no Python loop over worlds or vehicles in :meth:`FleetCore.step`.
The PettingZoo and Gymnasium envs are B = 1; :class:`~.vector_env.FleetVectorEnv`
is B > 1.  Nothing here imports gymnasium or pettingzoo.

Order of operations per step (the same as :func:`auv_coord_env.sim.closed_loop.simulate`):
the observation at step k is built from the state x_k, the desired depth z_d(t_k) and the
messages the vehicles sent with their previous actions; the action a_k gives the rudder
command ``a_k[0] * rudder_limit`` (held over the step) and the message ``a_k[1:]``
that the out-neighbours receive in observation k+1; the plant then advances by
``control_dt`` with ``substeps`` RK4 steps (:func:`auv_coord_env.dynamics.integrate.step`).

Observation layout: :class:`ObservationLayout` (the single definition; the
baselines decode observations with it).

Faults (config keys ``link_faults``, ``topology``, ``disturbances``,
``model_mismatch``; ``docs/scenarios.md``).  With all of them off the core takes
exactly the ideal path above (no fault object exists; bit-identical to the env
before faults existed).  Otherwise, per step:

1. the rudder command passes the actuator delay (``disturbances.actuator_delay``);
2. the plant advances with the external force (waves, pitch moment) and the
   water current evaluated at the state at the start of the step, held over it;
3. every vehicle *measures* its state (``disturbances.sensor_noise``): its own
   observation and the packet it sends hold the measured depth, pitch and pitch
   rate (and the depth rate computed from them); heave and surge are not
   corrupted;
4. the :class:`~auv_coord_env.faults.network.Network` delivers the packets
   (delay, loss, message rate, switching topology, hold, isolation policy):
   the slots' ``age`` is the age of the held data.

Rewards, termination and ``z_tilde`` / ``pitch_error`` always use the TRUE
state and the nominal (base) graph: the task does not change when links fail.
``reset`` draws, from the given generator and in this order: the initial depths,
the model mismatch (a plant per world and vehicle; the controllers keep the
nominal model), the disturbances' episode values, the network's fault states;
then the first measurement and delivery.  A seed therefore reproduces an
episode exactly, faults included.
"""

from __future__ import annotations

import dataclasses
from dataclasses import dataclass, field
from typing import Any, ClassVar

import numpy as np

from ..comms import Inbox, SlotTable
from ..control.smc import OwnMeasurements
from ..dynamics.integrate import step as plant_step
from ..dynamics.plant import (
    THETA, Q, U, W, X, Z, PlantCoefficients, coefficients, level_flight_state,
)
from ..faults.network import Network
from ..sim.closed_loop import depth_rate
from .config import REWARD_TERMS, EnvConfig
from .fast_step import OUT_ROWS, FusedStep, resolve_backend

__all__ = [
    "TERMINATION_REASONS",
    "FleetCore",
    "NonFiniteActions",
    "ObservationLayout",
    "Snapshot",
    "StepResult",
    "agent_infos",
]

#: Index = reason code of :attr:`StepResult.reason`; 0 means "not terminated".
#: Codes grow with priority: when several hold, the world reports the largest.
TERMINATION_REASONS: tuple[str | None, ...] = (None, "max_pitch", "max_depth", "surface",
                                                "non_finite")


_new_result = object.__new__
_FLOAT64 = np.dtype(np.float64)

# rows of the fused step's output table (fast_step.OUT_ROWS)
_ROW_REWARD, _ROW_INDIVIDUAL = OUT_ROWS.index("reward"), OUT_ROWS.index("individual")
_ROW_TERMS = OUT_ROWS.index(REWARD_TERMS[0])
_ROW_ZT, _ROW_PE = OUT_ROWS.index("z_tilde"), OUT_ROWS.index("pitch_error")
assert OUT_ROWS[_ROW_TERMS:_ROW_TERMS + len(REWARD_TERMS)] == REWARD_TERMS
assert OUT_ROWS[_ROW_TERMS + len(REWARD_TERMS):] == ("z_tilde", "pitch_error")
assert max(_ROW_REWARD, _ROW_INDIVIDUAL) < _ROW_TERMS  # reset_into zeroes rows [0, terms end)
assert REWARD_TERMS == ("depth", "pitch", "effort", "termination")  # agent_infos' literals


@dataclass(frozen=True)
class ObservationLayout:
    """Layout of one agent's observation vector (float64), the only definition of it.

    With ``K = n_slots`` neighbour slots (the graph's largest number of follower
    in-neighbours, :attr:`auv_coord_env.comms.SlotTable.n_slots`) and
    ``M = message_dim``:

    ======================  ==========================================  =======  ==========
    index                   quantity                                    unit     bounds
    ======================  ==========================================  =======  ==========
    0  ``DEPTH``            own depth z (positive down)                 m        (-inf, inf)
    1  ``PITCH``            own pitch theta (nose up positive)          rad      (-inf, inf)
    2  ``PITCH_RATE``       own pitch rate q                            rad/s    (-inf, inf)
    3  ``HEAVE``            own heave velocity w (body, down)           m/s      (-inf, inf)
    4  ``SURGE``            own surge velocity u (body, forward)        m/s      (-inf, inf)
    5  ``LEADER_CONNECTED`` 1 if the vehicle hears v0 (a*_i0 > 0)       --       [0, 1]
    6  ``LEADER_WEIGHT``    normalised weight a_i0                      --       [0, 1]
    7  ``DESIRED_DEPTH``    z_d (0 if not connected)                    m        (-inf, inf)
    8  ``DESIRED_DEPTH_RATE`` dz_d/dt (0 if not connected)              m/s      (-inf, inf)
    9 + k*S + 0             slot k: valid flag                          --       [0, 1]
    9 + k*S + 1             slot k: weight a_ij (0 if invalid)          --       [0, 1]
    9 + k*S + 2             slot k: age of the data                     s        [0, inf)
    9 + k*S + 3             slot k: neighbour depth z_j                 m        (-inf, inf)
    9 + k*S + 4             slot k: neighbour depth rate dz_j/dt        m/s      (-inf, inf)
    9 + k*S + 5             slot k: neighbour pitch theta_j             rad      (-inf, inf)
    9 + k*S + 6             slot k: neighbour pitch rate q_j            rad/s    (-inf, inf)
    9 + k*S + 7 + m         slot k: message float m of neighbour j      --       [-1, 1]
    ======================  ==========================================  =======  ==========

    ``S = 7 + M`` is :attr:`slot_dim`, ``obs_dim = 9 + K * S``.  Invalid
    (padding) slots are all zero.  Slot k of vehicle i always holds the same
    sender (its k-th follower in-neighbour in increasing index order).
    """

    n_slots: int  # K
    message_dim: int  # M

    # own sensors
    DEPTH: ClassVar[int] = 0
    PITCH: ClassVar[int] = 1
    PITCH_RATE: ClassVar[int] = 2
    HEAVE: ClassVar[int] = 3
    SURGE: ClassVar[int] = 4
    # leader block
    LEADER_CONNECTED: ClassVar[int] = 5
    LEADER_WEIGHT: ClassVar[int] = 6
    DESIRED_DEPTH: ClassVar[int] = 7
    DESIRED_DEPTH_RATE: ClassVar[int] = 8
    OWN: ClassVar[slice] = slice(0, 5)
    LEADER: ClassVar[slice] = slice(5, 9)
    SLOTS_START: ClassVar[int] = 9
    # offsets inside one slot
    SLOT_VALID: ClassVar[int] = 0
    SLOT_WEIGHT: ClassVar[int] = 1
    SLOT_AGE: ClassVar[int] = 2
    SLOT_DEPTH: ClassVar[int] = 3
    SLOT_DEPTH_RATE: ClassVar[int] = 4
    SLOT_PITCH: ClassVar[int] = 5
    SLOT_PITCH_RATE: ClassVar[int] = 6
    SLOT_MESSAGE: ClassVar[int] = 7  # first message float
    SLOT_BASE_DIM: ClassVar[int] = 7

    OWN_NAMES: ClassVar[tuple[str, ...]] = (
        "depth", "pitch", "pitch_rate", "heave", "surge",
        "leader_connected", "leader_weight", "desired_depth", "desired_depth_rate",
    )
    SLOT_NAMES: ClassVar[tuple[str, ...]] = (
        "valid", "weight", "age", "depth", "depth_rate", "pitch", "pitch_rate",
    )

    def __post_init__(self) -> None:
        for name in ("n_slots", "message_dim"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
                raise ValueError(f"{name}: must be an integer >= 0, got {v!r}")

    @property
    def slot_dim(self) -> int:
        """S = 7 + M floats per neighbour slot."""
        return self.SLOT_BASE_DIM + self.message_dim

    @property
    def obs_dim(self) -> int:
        """9 + K * S."""
        return self.SLOTS_START + self.n_slots * self.slot_dim

    @property
    def slots(self) -> slice:
        """All neighbour slots, ``obs[..., layout.slots]`` has K * S entries."""
        return slice(self.SLOTS_START, self.obs_dim)

    def slot(self, k: int) -> slice:
        """Slot ``k`` (0-based): ``obs[..., layout.slot(k)]`` has S entries."""
        if not 0 <= k < self.n_slots:
            raise IndexError(f"slot: k must be in [0, {self.n_slots}), got {k}")
        start = self.SLOTS_START + k * self.slot_dim
        return slice(start, start + self.slot_dim)

    def index(self, k: int, offset: int) -> int:
        """Flat index of field ``offset`` (e.g. ``SLOT_PITCH``) in slot ``k``."""
        if not 0 <= offset < self.slot_dim:
            raise IndexError(f"offset: must be in [0, {self.slot_dim}), got {offset}")
        return self.slot(k).start + offset

    def slot_view(self, obs: np.ndarray) -> np.ndarray:
        """``obs[..., slots]`` reshaped to ``(..., K, S)`` (a view for contiguous input)."""
        obs = np.asarray(obs)
        return obs[..., self.slots].reshape(obs.shape[:-1] + (self.n_slots, self.slot_dim))

    @property
    def names(self) -> tuple[str, ...]:
        """Name of every index, e.g. ``"slot1.pitch"``, ``"slot0.message1"``."""
        per_slot = self.SLOT_NAMES + tuple(f"message{m}" for m in range(self.message_dim))
        return self.OWN_NAMES + tuple(
            f"slot{k}.{n}" for k in range(self.n_slots) for n in per_slot
        )

    def bounds(self) -> tuple[np.ndarray, np.ndarray]:
        """(low, high), each shape (obs_dim,), float64, as in the class table."""
        both = np.stack([np.full(self.obs_dim, -np.inf), np.full(self.obs_dim, np.inf)])
        for i in (self.LEADER_CONNECTED, self.LEADER_WEIGHT):
            both[:, i] = (0.0, 1.0)
        s = self.slot_view(both)  # a view into ``both``
        s[0, :, self.SLOT_VALID] = s[0, :, self.SLOT_WEIGHT] = s[0, :, self.SLOT_AGE] = 0.0
        s[1, :, self.SLOT_VALID] = s[1, :, self.SLOT_WEIGHT] = 1.0
        s[0, :, self.SLOT_MESSAGE:] = -1.0
        s[1, :, self.SLOT_MESSAGE:] = 1.0
        return both[0].copy(), both[1].copy()

    # ------------------------------------------------------------ decoding
    def own_measurements(self, obs: np.ndarray) -> OwnMeasurements:
        """The agent's own sensors, arrays of shape ``obs.shape[:-1]``."""
        obs = np.asarray(obs, dtype=float)
        return OwnMeasurements(
            u=obs[..., self.SURGE], w=obs[..., self.HEAVE], q=obs[..., self.PITCH_RATE],
            z=obs[..., self.DEPTH], theta=obs[..., self.PITCH],
        )

    def inbox(self, obs: np.ndarray) -> Inbox:
        """What the agent received, as the controllers' :class:`~auv_coord_env.comms.Inbox`.

        ``obs`` of shape (..., obs_dim), typically (B, N, obs_dim): the result
        has the (B, N) / (B, N, K) / (B, N, K, M) shapes of ``SlotTable.deliver``.
        """
        obs = np.asarray(obs, dtype=float)
        s = self.slot_view(obs)
        return Inbox(
            leader_weight=obs[..., self.LEADER_WEIGHT],
            leader_depth=obs[..., self.DESIRED_DEPTH],
            leader_depth_rate=obs[..., self.DESIRED_DEPTH_RATE],
            weight=s[..., self.SLOT_WEIGHT],
            valid=s[..., self.SLOT_VALID] > 0.5,
            age=s[..., self.SLOT_AGE],
            depth=s[..., self.SLOT_DEPTH],
            depth_rate=s[..., self.SLOT_DEPTH_RATE],
            pitch=s[..., self.SLOT_PITCH],
            pitch_rate=s[..., self.SLOT_PITCH_RATE],
            message=s[..., self.SLOT_MESSAGE:],
        )


@dataclass
class Snapshot:
    """Observation and diagnostics of the current state of all worlds.

    ``obs`` (B, N, obs_dim); ``z_tilde`` and ``pitch_error`` (B, N) [m, rad], the
    coordinated errors of the true states; ``t`` and ``desired_depth`` (B,) [s, m].
    ``disconnected`` and ``isolated`` (B, N) bool: the network's status (no path
    from v0 over working links; no usable input, so the isolation policy acts),
    None when the config has no communication faults.
    """

    obs: np.ndarray
    z_tilde: np.ndarray
    pitch_error: np.ndarray
    t: np.ndarray
    desired_depth: np.ndarray
    disconnected: np.ndarray | None = field(default=None, kw_only=True)
    isolated: np.ndarray | None = field(default=None, kw_only=True)


@dataclass
class StepResult(Snapshot):
    """A :class:`Snapshot` after a step plus its outcome.

    ``reward`` (B, N), after team mixing; ``individual`` (B, N), before it;
    ``terms`` maps each name of :data:`~.config.REWARD_TERMS` to its signed,
    weighted value (B, N) (they sum to ``individual``); ``terminated`` and
    ``truncated`` (B,) bool; ``reason`` (B,) int8 code into
    :data:`TERMINATION_REASONS`.
    """

    reward: np.ndarray
    individual: np.ndarray
    terms: dict[str, np.ndarray]
    terminated: np.ndarray
    truncated: np.ndarray
    reason: np.ndarray
    #: The fused path's output table (rows :data:`~.fast_step.OUT_ROWS`, each (B, N)),
    #: of which ``reward``, ``individual``, ``terms``, ``z_tilde`` and ``pitch_error``
    #: are row views; None on the numpy path.  Lets :func:`agent_infos` convert all
    #: per-agent floats in one ``tolist``.
    table: np.ndarray | None = field(default=None, kw_only=True, repr=False, compare=False)

    def replace_worlds(self, mask: np.ndarray, snap: Snapshot) -> None:
        """In place: worlds in ``mask`` take ``snap``'s values and a neutral outcome
        (reward 0, not done), as after an autoreset."""
        for name in ("obs", "z_tilde", "pitch_error", "t", "desired_depth", "disconnected",
                     "isolated"):
            mine, theirs = getattr(self, name), getattr(snap, name)
            if mine is not None and theirs is not None:
                mine[mask] = theirs[mask]
        for arr in (self.reward, self.individual, *self.terms.values()):
            arr[mask] = 0.0
        self.terminated[mask] = False
        self.truncated[mask] = False
        self.reason[mask] = 0


class NonFiniteActions(ValueError):
    """``FleetCore.step(..., check_finite=True)``: an action is NaN or infinite; nothing
    was changed.  ``finite`` (B, N) bool: which vehicles' actions are finite."""

    def __init__(self, actions: np.ndarray) -> None:
        self.finite = np.isfinite(actions).all(axis=-1)
        bad = np.argwhere(~self.finite)
        super().__init__(f"actions: must be finite; non-finite for (world, vehicle) "
                         f"{[tuple(int(i) for i in ij) for ij in bad[:5]]}")


class _FusedResult(StepResult):
    """The :class:`StepResult` of the fused path.  It holds the output table (rows
    :data:`~.fast_step.OUT_ROWS`) and makes the row views ``z_tilde``,
    ``pitch_error``, ``individual``, ``terms`` and ``desired_depth`` when first read
    (then they are ordinary attributes): the same values, fewer numpy calls for the
    shells that do not read them.  ``dataclasses.fields``, ``replace``, ``asdict``,
    ``repr``, pickling and ``replace_worlds`` see every field."""

    def __getattr__(self, name: str) -> Any:  # only for attributes not yet made
        d = self.__dict__
        try:
            tab = d["table"]
        except KeyError:
            raise AttributeError(name) from None
        if name == "z_tilde":
            value: Any = tab[_ROW_ZT]
        elif name == "pitch_error":
            value = tab[_ROW_PE]
        elif name == "individual":
            value = tab[_ROW_INDIVIDUAL]
        elif name == "terms":
            value = {"depth": tab[_ROW_TERMS], "pitch": tab[_ROW_TERMS + 1],
                     "effort": tab[_ROW_TERMS + 2], "termination": tab[_ROW_TERMS + 3]}
        elif name == "desired_depth":
            value = d["_clock"][1]
        else:
            raise AttributeError(name)
        d[name] = value
        return value


class FleetCore:
    """B worlds of N vehicles: plant state, actuators, messages, clocks.

    Parameters
    ----------
    config
        The validated :class:`~.config.EnvConfig`.
    n_worlds
        B >= 1.

    Attributes
    ----------
    x : ndarray, shape (B, N, 6)
        Plant states (layout :data:`auv_coord_env.dynamics.plant.STATE_NAMES`).
    rudder : ndarray, shape (B, N)
        Actual rudder angle [rad] (after the actuator).
    message : ndarray, shape (B, N, M)
        The message part of each vehicle's last action (zeros after reset).
    steps : ndarray, shape (B,), int64
        Control steps since each world's reset; time is ``steps * control_dt``.

        ``x``, ``rudder``, ``message`` and ``steps`` are the state buffers (float64
        / int64, C order): ``step`` and ``reset`` update them **in place**, on both
        paths, so copy them to keep a value.  (The fused kernel writes the new
        state over the old one; fresh state arrays cost ~0.6 us of a ~12 us step.)
        The step's outputs (observations, rewards, flags) are fresh arrays.
    network : Network or None
        The communication fault model (None: ideal delivery through ``slots``);
        ``network.status()`` has the full link state of the last delivery.
    disturbances : DisturbanceState or None
        The runtime disturbance state (None: no disturbance configured).
    true_vehicles : ndarray of Vehicle, shape (B, N), or None
        The plants drawn by the model mismatch at the last reset (None: the
        nominal ``vehicles``).
    backend_used : str
        ``"numba"`` (the fused step of :mod:`.fast_step`) or ``"numpy"`` (the
        reference path); see :meth:`set_backend`.

    ``backend``: ``"auto"`` (default: the fused numba step when numba is installed
    and no fault is configured, else numpy), ``"numba"`` (raises ImportError without
    numba, ValueError with faults) or ``"numpy"``.  Both paths give the same
    results (``tests/test_fast_path.py``).
    """

    def __init__(self, config: EnvConfig, n_worlds: int = 1, backend: str = "auto") -> None:
        if not isinstance(config, EnvConfig):
            raise TypeError(f"config: expected an EnvConfig, got {type(config).__name__}")
        if isinstance(n_worlds, bool) or not isinstance(n_worlds, (int, np.integer)) \
                or n_worlds < 1:
            raise ValueError(f"n_worlds: must be an integer >= 1, got {n_worlds!r}")
        self.config = config
        self.n_worlds = B = int(n_worlds)
        self.graph = config.comm_graph
        self.n_vehicles = N = self.graph.n_vehicles
        # the ideal slot table, or the fault Network (its slots span the union of
        # every graph the topology can take, so a layout holds for the episode)
        self.network: Network | None = None
        if config.network_enabled:
            self.network = Network(
                self.graph, faults=config.link_faults,  # type: ignore[arg-type]
                topology=config.topology.schedule(),  # type: ignore[union-attr]
                dt=config.control_dt, batch_shape=(B,),
            )
            self.slots = self.network.slots
        else:
            self.slots = SlotTable.from_graph(self.graph)
        self.layout = ObservationLayout(self.slots.n_slots, config.message_dim)
        self.message_dim = M = config.message_dim
        self.action_dim = 1 + M
        self.dt = config.control_dt
        self.substeps = config.substeps
        self.episode_steps = config.n_steps

        vehicles = config.vehicles
        self.vehicles = vehicles
        # one model for all (scalar arrays, as the core simulator) or one per vehicle (N,)
        self.plant = coefficients(vehicles[0] if len(set(vehicles)) == 1 else list(vehicles))
        self.rudder_limit = np.broadcast_to(self.plant.rudder_limit, (N,)).astype(float)
        self._speed0 = (np.array([v.cruise_speed for v in vehicles]) if config.initial_speed
                        is None else np.full(N, config.initial_speed))
        self._x0_along = -np.arange(N) * config.along_track_spacing

        # z_d(t_k) and its rate for every step index k = 0..episode_steps, from the
        # schedule itself (exactly what the core simulator evaluates at t = k dt)
        E = self.episode_steps
        sched = config.desired_depth
        if len(sched.times) == 1:
            self._zd = np.full(E + 1, sched.depths[0])
            self._zd_rate = np.zeros(E + 1)
        else:
            table = np.array([sched(t) for t in np.arange(E + 1) * self.dt])
            self._zd, self._zd_rate = table[:, 0].copy(), table[:, 1].copy()

        # graph constants used by the reward (the true states, not the inbox)
        self.leader_connected = self.graph.leader_connected.astype(float)  # (N,)

        w = config.reward_weights
        self._w = {name: getattr(w, name) for name in REWARD_TERMS}
        self._team = config.team_reward

        # faults: nothing of them exists when they are off (the ideal fast path)
        dist = config.disturbances
        self.disturbances = dist.make_state() if dist.enabled else None  # type: ignore[union-attr]
        mm = config.model_mismatch
        self._mismatch = mm if mm.enabled else None  # type: ignore[union-attr]
        self.true_vehicles: np.ndarray | None = None
        if self._mismatch is not None:
            self.true_vehicles = np.empty((B, N), dtype=object)
            for b in range(B):
                self.true_vehicles[b] = list(vehicles)
        self._faulty = config.faults_enabled
        # A measurement with noise or a delivery with memory is made once per
        # reset/step and kept; snapshot() returns the kept observation.
        self._kept_obs = self.network is not None or dist.sensor_noise.enabled  # type: ignore
        self._obs: np.ndarray | None = None
        self._disconnected: np.ndarray | None = None
        self._isolated: np.ndarray | None = None

        self.x = np.zeros((B, N, 6))
        self.rudder = np.zeros((B, N))
        self.message = np.zeros((B, N, M))
        self.steps = np.zeros(B, dtype=np.int64)
        self._initialised = False
        self._action_shape = (B, N, self.action_dim)
        self._fused: FusedStep | None = None
        self.backend_used = "numpy"
        self.set_backend(backend)

    def set_backend(self, backend: str) -> str:
        """Choose the step path (see the class docstring); returns the one used.

        May be called at any time: the state is shared by both paths.
        """
        used = resolve_backend(backend, self._faulty)
        self._fused = FusedStep(self) if used == "numba" else None
        self.backend_used = used
        return used

    # ------------------------------------------------------------------ sizes
    @property
    def obs_dim(self) -> int:
        return self.layout.obs_dim

    @property
    def state_dim(self) -> int:
        """Length of one world's :meth:`global_state`: N (6 + 1 + M) + 3."""
        return self.n_vehicles * (6 + 1 + self.message_dim) + 3

    @property
    def t(self) -> np.ndarray:
        """Time of each world [s], shape (B,)."""
        return self.steps * self.dt

    # ------------------------------------------------------------------ reset
    def initial_depths(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """Initial depths for ``n`` worlds, shape (n, N) [m]; draws from ``rng`` only."""
        cfg = self.config
        if cfg.initial_depths is not None:
            return np.broadcast_to(np.asarray(cfg.initial_depths), (n, self.n_vehicles))
        if not isinstance(rng, np.random.Generator):
            raise TypeError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
        lo, hi = cfg.initial_depth_range
        return rng.uniform(lo, hi, size=(n, self.n_vehicles))

    def reset(self, rng: np.random.Generator | None, mask: np.ndarray | None = None,
              depths: np.ndarray | None = None) -> Snapshot:
        """Reset the worlds in ``mask`` (all when None) and return the snapshot of all worlds.

        Parameters
        ----------
        rng
            The env's generator; every random draw comes from it (may be None
            only when the initial depths are fixed or given and no fault is on).
        mask
            Bool array (B,): the worlds to reset (for autoreset).  The other
            worlds keep their state, fault states included.  With faults, the
            first reset always resets every world (fault states exist for all
            worlds or none), so ``depths`` must then be given for all B worlds.
        depths
            Optional initial depths (n_reset, N) [m] overriding the config.

        Draw order: initial depths, model mismatch, disturbances, network, then
        the first measurement and delivery.
        """
        self._reset_state(rng, mask, depths)
        return self.snapshot()

    def _reset_state(self, rng: np.random.Generator | None, mask: np.ndarray | None = None,
                     depths: np.ndarray | None = None) -> None:
        """``reset`` without building the snapshot."""
        m = np.ones(self.n_worlds, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        if m.shape != (self.n_worlds,):
            raise ValueError(f"mask: expected shape ({self.n_worlds},), got {m.shape}")
        if self._faulty and not isinstance(rng, np.random.Generator):
            raise TypeError(
                "rng: the config has faults, which draw from the env's generator; expected a "
                f"numpy.random.Generator, got {type(rng).__name__}"
            )
        if self._faulty and not self._initialised:
            m = np.ones(self.n_worlds, dtype=bool)  # fault states exist for all worlds or none
        every = bool(m.all())
        n = int(m.sum())
        if n:
            if depths is None:
                z0 = self.initial_depths(rng, n)
            else:
                z0 = np.asarray(depths, dtype=float)
                if z0.shape not in ((self.n_vehicles,), (n, self.n_vehicles)) \
                        or not np.isfinite(z0).all():
                    raise ValueError(
                        f"depths: expected finite initial depths of shape ({self.n_vehicles},) "
                        f"or ({n}, {self.n_vehicles}), got {z0.shape}"
                    )
            speed = self._speed0
            if self._mismatch is not None:
                assert rng is not None and self.true_vehicles is not None
                drawn = self._draw_plants(rng, n)
                self.true_vehicles[m] = drawn
                self.plant = self._plant_with(m, every, drawn)
                if self.config.initial_speed is None:  # each plant's own cruise speed
                    speed = np.vectorize(lambda v: v.cruise_speed, otypes=[float])(drawn)
            x0 = level_flight_state((n, self.n_vehicles), speed, z0)
            x0[..., X] = self._x0_along
            self.x[m] = x0
            self.rudder[m] = 0.0
            self.message[m] = 0.0
            self.steps[m] = 0
            if self.disturbances is not None:
                assert rng is not None
                self.disturbances.reset(rng, (self.n_worlds, self.n_vehicles),
                                        None if every else m)
            if self.network is not None:
                assert rng is not None
                self.network.reset(rng, None if every else m)
        self._initialised = True
        if self._kept_obs and n:
            with np.errstate(over="ignore", invalid="ignore"):
                self._observe(None if every else m)

    def _plant_with(self, m: np.ndarray, every: bool, drawn: np.ndarray) -> PlantCoefficients:
        """The plant coefficients after the worlds in ``m`` took the vehicles ``drawn``
        (n, N): only those are computed (``coefficients`` loops over vehicles in Python:
        ~18 ms for 1,024 x 3, where a masked reset of 8 worlds needs 24 of them), the
        other worlds' rows are copied.  Equal to ``coefficients(self.true_vehicles)``,
        element for element (tested).  A new object: the plant kernel's pack cache is
        keyed by it."""
        old = self.plant
        if every or old.shape != (self.n_worlds, self.n_vehicles):
            return coefficients(self.true_vehicles)
        new = coefficients(drawn)
        fields = {}
        for f in dataclasses.fields(old):
            if f.name == "shape":
                continue
            arr = getattr(old, f.name).copy()
            arr[m] = getattr(new, f.name)
            fields[f.name] = arr
        return PlantCoefficients(shape=old.shape, **fields)

    def _draw_plants(self, rng: np.random.Generator, n: int) -> np.ndarray:
        """True vehicles for ``n`` worlds, object array (n, N), drawn by the model mismatch."""
        assert self._mismatch is not None
        vs = self.vehicles
        if len(set(vs)) == 1:
            return self._mismatch.sample(vs[0], rng, (n, self.n_vehicles))
        out = np.empty((n, self.n_vehicles), dtype=object)
        for j, v in enumerate(vs):  # a heterogeneous fleet: around each vehicle's own model
            out[:, j] = self._mismatch.sample(v, rng, (n,))
        return out

    # ------------------------------------------------------------------- step
    def step(self, actions: np.ndarray, *, check_finite: bool = False) -> StepResult:
        """Advance every world by one control step.

        Parameters
        ----------
        actions : ndarray, shape (B, N, 1 + M)
            Normalised actions, clipped here to [-1, 1]: ``a[..., 0] * rudder_limit``
            is the rudder command [rad], ``a[..., 1:]`` the message.  A NaN that
            reaches the core makes the state non-finite and terminates the world.
        check_finite
            Raise :class:`NonFiniteActions` (nothing changed) instead if an action
            is not finite; the shells use it (and name the agent); on the fused path
            the check costs nothing extra.
        """
        if not self._initialised:
            raise RuntimeError("FleetCore.step: call reset() first")
        # (the identity test is the cheap form of ``dtype == float64``; an equal dtype
        # that is another object takes asarray, which returns the array itself)
        a = actions if type(actions) is np.ndarray and actions.dtype is _FLOAT64 \
            else np.asarray(actions, dtype=float)
        if a.shape != self._action_shape:
            raise ValueError(
                f"actions: expected shape (B, N, 1+M) = "
                f"({self.n_worlds}, {self.n_vehicles}, {self.action_dim}), got {a.shape}"
            )
        if self._fused is not None:
            return self._fused_step(a, check_finite)
        if check_finite and not np.isfinite(a).all():
            raise NonFiniteActions(a)
        a = np.clip(a, -1.0, 1.0)
        command = a[..., 0] * self.rudder_limit
        # the state arrays are advanced in place on both paths (the fused kernel's way)
        self.message[...] = a[..., 1:]
        # The plant is time invariant (t is only part of the common signature), so
        # one t serves worlds whose clocks differ.  A world that diverged is
        # terminated below; its overflow warnings are not news.
        with np.errstate(over="ignore", invalid="ignore"):
            if self._faulty:
                x, rudder = self._disturbed_plant_step(command)
            else:
                x, rudder = plant_step(
                    self.x, self.rudder, command, self.plant, self.dt, self.substeps
                )
            self.x[...] = x
            self.rudder[...] = rudder
            self.steps += 1
            if self._kept_obs:
                self._observe(None)
            snap = self._snapshot()
            reason = self._termination_reason()
            terminated = reason != 0
            truncated = (self.steps >= self.episode_steps) & ~terminated
            reward, individual, terms = self._reward(snap, terminated)
        return StepResult(
            obs=snap.obs, z_tilde=snap.z_tilde, pitch_error=snap.pitch_error, t=snap.t,
            desired_depth=snap.desired_depth, reward=reward, individual=individual, terms=terms,
            terminated=terminated, truncated=truncated, reason=reason,
            disconnected=snap.disconnected, isolated=snap.isolated,
        )

    def _fused_step(self, a: np.ndarray, check_finite: bool) -> StepResult:
        """``step`` on the fused numba path (no fault configured): one compiled call that
        advances x, rudder, message and steps in place."""
        obs, tab, clock, reason, done, n_bad = self._fused.step(  # type: ignore[union-attr]
            self.x, self.rudder, self.message, self.steps,
            a if a.flags.c_contiguous else np.ascontiguousarray(a), self.plant, check_finite)
        if n_bad and check_finite:  # nothing was changed
            raise NonFiniteActions(a)
        # StepResult(...) without the generated __init__ (15 keyword arguments) and with
        # the row views that the shells rarely read made on first access (_FusedResult):
        # together ~2 us of a ~14 us step at B = 1
        res = _new_result(_FusedResult)
        res.__dict__ = {
            "obs": obs, "t": clock[0], "disconnected": None, "isolated": None,
            "reward": tab[_ROW_REWARD], "terminated": done[0], "truncated": done[1],
            "reason": reason, "table": tab, "_clock": clock, "_done": done,
        }
        return res

    def reset_into(self, result: StepResult, rng: np.random.Generator | None,
                   mask: np.ndarray) -> None:
        """Autoreset: reset the worlds in ``mask`` and write their first snapshot into
        ``result`` with a neutral outcome, in place.

        The same as ``result.replace_worlds(mask, self.reset(rng, mask))``, which is
        what the numpy path does; the fused path observes only the reset worlds.
        """
        if self._fused is None:
            result.replace_worlds(mask, self.reset(rng, mask))
            return
        m = np.asarray(mask, dtype=bool)
        self._reset_state(rng, m)
        idx = np.flatnonzero(m)
        self._fused.observe_into(self.x, np.ascontiguousarray(self.message), self.steps, idx,
                                 result.obs, result.z_tilde, result.pitch_error, result.t,
                                 result.desired_depth)
        d = result.__dict__
        if "_done" in d:  # a fused step's result: rows of one table, flags of one array
            d["table"][:_ROW_TERMS + len(REWARD_TERMS), idx] = 0.0  # rewards and terms
            d["_done"][:, idx] = False
        else:
            for arr in (result.reward, result.individual, *result.terms.values()):
                arr[idx] = 0.0
            result.terminated[idx] = False
            result.truncated[idx] = False
        result.reason[idx] = 0

    def _disturbed_plant_step(self, command: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The plant step with actuator delay, external forces and current (held over it)."""
        ext = cur = None
        d = self.disturbances
        if d is not None:
            spec = self.config.disturbances
            if spec.has_external:  # type: ignore[union-attr]
                ext = d.external(self.t[:, None], self.x)
            if spec.current.enabled:  # type: ignore[union-attr]
                cur = d.current_at(self.x)
            command = d.actuator(command)
        return plant_step(self.x, self.rudder, command, self.plant, self.dt, self.substeps,
                          external=ext, current=cur)

    def _observe(self, mask: np.ndarray | None) -> None:
        """Measure and deliver now; keep the observation and the network status.

        ``mask`` (B,) bool: only these worlds are new (a masked reset); the others
        keep their kept observation and their network state is not advanced.
        """
        x = self.x
        xm = self.disturbances.measure(x) if self.disturbances is not None else x
        zd, zd_rate = self.desired()
        args = (xm[..., Z], depth_rate(xm), xm[..., THETA], xm[..., Q], self.message, zd, zd_rate)
        net = self.network
        if net is None:
            inbox = self.slots.deliver(*args)
            connected = self.leader_connected
        else:
            inbox = (net.deliver(self.t, *args) if mask is None
                     else _deliver_some(net, mask, self.t, args))
            connected = (inbox.leader_weight > 0.0).astype(float)
            status = net.status()
            self._disconnected, self._isolated = status["disconnected"], status["isolated"]
        obs = self._encode(xm, inbox, connected)
        if mask is None or self._obs is None:
            self._obs = obs
        else:
            kept = self._obs.copy()  # a returned snapshot may hold the old array
            kept[mask] = obs[mask]
            self._obs = kept

    # ------------------------------------------------------------- internals
    def desired(self) -> tuple[np.ndarray, np.ndarray]:
        """(z_d, dz_d/dt) of each world now, shape (B,) each [m, m/s]."""
        k = np.minimum(self.steps, self.episode_steps)  # a finished world may be stepped once
        return self._zd[k], self._zd_rate[k]

    def snapshot(self) -> Snapshot:
        """Observations and coordinated errors of the current state (no side effects).

        With sensor noise or communication faults the observation is the one
        made at the last reset/step (measuring again would draw new noise and
        advance the network); without, it is computed from the current state.
        """
        if self._fused is not None:
            obs, err, clock = self._fused.observe(
                np.ascontiguousarray(self.x), np.ascontiguousarray(self.message), self.steps)
            return Snapshot(obs=obs, z_tilde=err[0], pitch_error=err[1], t=clock[0],
                            desired_depth=clock[1])
        with np.errstate(over="ignore", invalid="ignore"):
            snap = self._snapshot()
        if self._kept_obs:
            snap.obs = snap.obs.copy()
        return snap

    def _snapshot(self) -> Snapshot:
        x = self.x
        zd, zd_rate = self.desired()
        z, th = x[..., Z], x[..., THETA]
        disconnected = isolated = None
        if self._kept_obs:
            obs = self._obs
            if self.network is not None:
                disconnected, isolated = self._disconnected, self._isolated
        else:
            inbox = self.slots.deliver(z, depth_rate(x), th, x[..., Q], self.message, zd, zd_rate)
            obs = self._encode(x, inbox, self.leader_connected)
        # Coordinated errors of the true states, eq. (15) and e = L theta (leader
        # depth z_d, leader pitch 0), through the graph's own neighbour average.
        zero = np.zeros((self.n_worlds, 1))
        z_ref = self.graph.neighbour_average(np.concatenate([zd[:, None], z], axis=-1))
        th_ref = self.graph.neighbour_average(np.concatenate([zero, th], axis=-1))
        z_tilde, e = z - z_ref, th - th_ref
        return Snapshot(obs=obs, z_tilde=z_tilde, pitch_error=e, t=self.t, desired_depth=zd,
                        disconnected=disconnected, isolated=isolated)

    def _encode(self, x: np.ndarray, inbox: Inbox, connected: np.ndarray) -> np.ndarray:
        """Observations (B, N, obs_dim) from the (measured) states x and the inbox."""
        L = self.layout
        obs = np.empty((self.n_worlds, self.n_vehicles, L.obs_dim))
        obs[..., L.DEPTH] = x[..., Z]
        obs[..., L.PITCH] = x[..., THETA]
        obs[..., L.PITCH_RATE] = x[..., Q]
        obs[..., L.HEAVE] = x[..., W]
        obs[..., L.SURGE] = x[..., U]
        obs[..., L.LEADER_CONNECTED] = connected
        obs[..., L.LEADER_WEIGHT] = inbox.leader_weight
        obs[..., L.DESIRED_DEPTH] = inbox.leader_depth
        obs[..., L.DESIRED_DEPTH_RATE] = inbox.leader_depth_rate
        if L.n_slots:
            s = L.slot_view(obs)
            s[..., L.SLOT_VALID] = inbox.valid
            s[..., L.SLOT_WEIGHT] = inbox.weight
            s[..., L.SLOT_AGE] = inbox.age
            s[..., L.SLOT_DEPTH] = inbox.depth
            s[..., L.SLOT_DEPTH_RATE] = inbox.depth_rate
            s[..., L.SLOT_PITCH] = inbox.pitch
            s[..., L.SLOT_PITCH_RATE] = inbox.pitch_rate
            s[..., L.SLOT_MESSAGE:] = inbox.message
        if not np.isfinite(obs).all():
            # only in a world that diverged (it terminates): keep obs in the space
            np.nan_to_num(obs, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
        return obs

    def _termination_reason(self) -> np.ndarray:
        x = self.x
        z, th = x[..., Z], x[..., THETA]
        cfg = self.config
        reason = (np.abs(th) > cfg.max_pitch).any(axis=-1).astype(np.int8)  # 1
        np.maximum(reason, 2 * (z > cfg.max_depth).any(axis=-1), out=reason, casting="unsafe")
        np.maximum(reason, 3 * (z < 0.0).any(axis=-1), out=reason, casting="unsafe")
        np.maximum(reason, 4 * ~np.isfinite(x).all(axis=(-1, -2)), out=reason, casting="unsafe")
        return reason

    def _reward(self, snap: Snapshot, terminated: np.ndarray
                ) -> tuple[np.ndarray, np.ndarray, dict[str, np.ndarray]]:
        cfg, w = self.config, self._w
        yz = np.square(snap.z_tilde / cfg.depth_error_scale)
        yp = np.square(snap.pitch_error / cfg.pitch_error_scale)
        # y / (1 + y): quadratic near 0, saturating at 1 far away (bounded step cost);
        # fmin maps the NaN of a diverged world to the saturated cost 1
        cost_z = np.fmin(1.0 - 1.0 / (1.0 + yz), 1.0)
        cost_p = np.fmin(1.0 - 1.0 / (1.0 + yp), 1.0)
        cost_u = np.square(self.rudder / self.rudder_limit)
        terms = {
            "depth": -w["depth"] * cost_z + 0.0,  # + 0.0: no -0.0
            "pitch": -w["pitch"] * cost_p + 0.0,
            "effort": -w["effort"] * cost_u + 0.0,
            "termination": np.broadcast_to(
                -w["termination"] * terminated[:, None] + 0.0, cost_u.shape
            ).astype(float),
        }
        individual = terms["depth"] + terms["pitch"] + terms["effort"] + terms["termination"]
        if self._team == 0.0:
            return individual, individual, terms
        team = individual.mean(axis=-1, keepdims=True)
        return (1.0 - self._team) * individual + self._team * team, individual, terms

    # ------------------------------------------------------------ global state
    def global_state(self) -> np.ndarray:
        """Per world: x (N*6), rudder (N), message (N*M), z_d, dz_d/dt, t; shape (B, state_dim)."""
        zd, zd_rate = self.desired()
        B = self.n_worlds
        out = np.concatenate(
            [self.x.reshape(B, -1), self.rudder, self.message.reshape(B, -1),
             zd[:, None], zd_rate[:, None], self.t[:, None]], axis=-1,
        )
        if not np.isfinite(out).all():
            np.nan_to_num(out, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
        return out

    @staticmethod
    def reason_name(code: int) -> str | None:
        return TERMINATION_REASONS[int(code)]


def agent_infos(snap: Snapshot, world: int = 0) -> list[dict]:
    """Per-agent info dicts of world ``world`` (what the single-world shells return).

    Keys: ``t`` [s], ``z_tilde`` [m], ``pitch_error`` [rad], ``reward_terms``
    (signed weighted terms, see :data:`~.config.REWARD_TERMS`; zeros after a
    reset) and ``termination_reason`` (None or a name of
    :data:`TERMINATION_REASONS`); with communication faults configured also
    ``disconnected`` (no path from v0 over the working links) and ``isolated``
    (no usable input: the vehicle holds its last inbox, see
    :mod:`auv_coord_env.faults.network`), both bool.
    """
    t = float(snap.t.item(world))
    if isinstance(snap, StepResult):
        reason = TERMINATION_REASONS[snap.reason.item(world)]
        if snap.table is not None:  # the fused path: one tolist for every float
            sub = snap.table[_ROW_TERMS:, world]
            # few agents: one list per agent is cheapest; many: one list per quantity
            # (N lists per step made the cyclic GC run often enough to cost ~30 % at
            # N = 1,000, and grow faster than N)
            rows: Any = sub.T.tolist() if sub.shape[1] < 64 else zip(*sub.tolist())
        else:
            rows = zip(*(snap.terms[k][world].tolist() for k in REWARD_TERMS),
                       snap.z_tilde[world].tolist(), snap.pitch_error[world].tolist())
    else:
        reason = None
        zeros = [0.0] * snap.z_tilde.shape[-1]
        rows = zip(*([zeros] * len(REWARD_TERMS)), snap.z_tilde[world].tolist(),
                   snap.pitch_error[world].tolist())
    # rows: per agent the REWARD_TERMS values, z_tilde, pitch_error (dict literals: the
    # cheapest way to build N small dicts; the key order is REWARD_TERMS')
    infos: list[dict[str, Any]] = [
        {
            "t": t,
            "z_tilde": zt,
            "pitch_error": pe,
            "reward_terms": {"depth": d, "pitch": p, "effort": e, "termination": f},
            "termination_reason": reason,
        }
        for d, p, e, f, zt, pe in rows
    ]
    if snap.disconnected is not None and snap.isolated is not None:
        disc, iso = snap.disconnected[world].tolist(), snap.isolated[world].tolist()
        for i, info in enumerate(infos):
            info["disconnected"] = disc[i]
            info["isolated"] = iso[i]
    return infos


# ------------------------------------------------------------- masked delivery
def _deliver_some(net: Network, mask: np.ndarray, t: np.ndarray, args: tuple) -> Inbox:
    """``net.deliver`` that advances only the worlds in ``mask`` (B,).

    A masked reset (an autoreset of some worlds) needs the reset worlds' first
    delivery, but ``Network.deliver`` advances every world, and the others have
    had this step's delivery already.  So every per-world array of the network
    (leading axis B: counters, link and loss states, buffers, holds) of the
    other worlds is saved before and put back after.  The random stream still
    advances for all worlds (draws have fixed shapes), which keeps it seeded.
    A stopgap until ``Network.deliver`` takes a mask itself.
    """
    saved = _world_arrays(net, mask.shape[0])
    inbox = net.deliver(t, *args)
    keep = ~mask
    for path, old in saved.items():
        holder: Any = net
        for key in path[:-1]:
            holder = holder[key] if isinstance(holder, dict) else getattr(holder, key)
        key = path[-1]
        cur = holder[key] if isinstance(holder, dict) else getattr(holder, key)
        if cur.shape != old.shape:
            raise RuntimeError(f"Network.{'.'.join(map(str, path))} changed shape in deliver()")
        new = np.where(keep.reshape((-1,) + (1,) * (old.ndim - 1)), old, cur)
        if isinstance(holder, dict):
            holder[key] = new
        else:
            setattr(holder, key, new)
    return inbox


def _world_arrays(obj: Any, b: int, path: tuple = ()) -> dict[tuple, np.ndarray]:
    """Copies of the arrays with leading axis ``b`` in ``obj`` and its network-internal parts."""
    out: dict[tuple, np.ndarray] = {}
    items = obj.items() if isinstance(obj, dict) else vars(obj).items()
    for key, value in items:
        if isinstance(value, np.ndarray):
            if value.ndim and value.shape[0] == b:
                out[path + (key,)] = value.copy()
        elif isinstance(value, dict) or (
            type(value).__module__ == Network.__module__ and hasattr(value, "__dict__")
        ):
            out.update(_world_arrays(value, b, path + (key,)))
    return out
