"""The task, defined once: what an agent observes, what it is rewarded for, when an episode ends.

This module is the environment's ``Scenario`` (PettingZoo MPE) or ``BaseScenario``
(VMAS): the observation layout, the reward terms and their cost function, and the
termination reasons.  :class:`~.core.FleetCore` implements it twice - in numpy (the
reference) and in the fused numba step (:mod:`.fused`) - and both take every index,
code and weight from here: the module-level integers below are read by the compiled
kernels as compile-time constants, so the two backends cannot drift apart
(``tests/test_fast_path.py`` checks that they agree).

Nothing here imports gymnasium, pettingzoo or numba.
"""

from __future__ import annotations

import dataclasses
import math
from collections.abc import Mapping
from dataclasses import dataclass
from enum import IntEnum
from typing import Any, ClassVar

import numpy as np

from ..comms import Inbox
from ..control.depth_loop import coordinated_depth_reference
from ..control.smc import OwnMeasurements, critically_damped_step
from ..dynamics.plant import THETA, Q, U, W, Z

__all__ = [
    "LOWPASS_OMEGA",
    "MEMORY_LIMIT",
    "MEMORY_ZONE",
    "OBSERVATION_MEMORIES",
    "RESULT_ROWS",
    "REWARD_MODELS",
    "REWARD_TERMS",
    "TERMINATION_REASONS",
    "ObservationLayout",
    "RewardWeights",
    "TaskParams",
    "Termination",
    "band_cost",
    "integrate_memory",
    "memory_size",
    "observed_depth_error",
    "saturating_cost",
    "step_lowpass",
    "termination_codes",
    "write_rewards",
]

# ----------------------------------------------------------------- observation
# Indices of one agent's observation vector (the table of ObservationLayout).
OBS_DEPTH = 0
OBS_PITCH = 1
OBS_PITCH_RATE = 2
OBS_HEAVE = 3
OBS_SURGE = 4
OBS_LEADER_CONNECTED = 5
OBS_LEADER_WEIGHT = 6
OBS_DESIRED_DEPTH = 7
OBS_DESIRED_DEPTH_RATE = 8
#: First index of the neighbour slots (the length of the own + leader blocks).
OBS_SLOTS_START = 9
# Offsets inside one neighbour slot.
SLOT_VALID = 0
SLOT_WEIGHT = 1
SLOT_AGE = 2
SLOT_DEPTH = 3
SLOT_DEPTH_RATE = 4
SLOT_PITCH = 5
SLOT_PITCH_RATE = 6
#: Offset of the first message float; the slot's fixed part has this many floats.
SLOT_MESSAGE = 7


# ------------------------------------------------------------------ termination
class Termination(IntEnum):
    """Termination reason codes (``StepResult.reason``); 0 means "not terminated".

    Codes grow with priority: when several hold in a world, it reports the largest.
    """

    NONE = 0
    MAX_PITCH = 1  # any |theta| > max_pitch
    MAX_DEPTH = 2  # any z > max_depth
    SURFACE = 3  # any z < 0 (out of the water)
    NON_FINITE = 4  # the state is no longer finite (diverged)


#: Index = reason code; the name reported in ``infos["termination_reason"]``.
TERMINATION_REASONS: tuple[str | None, ...] = (None, "max_pitch", "max_depth", "surface",
                                                "non_finite")
assert len(TERMINATION_REASONS) == Termination.NON_FINITE + 1


# ----------------------------------------------------------------------- reward
#: Names of the reward terms, in the order they are reported.  ``team_depth`` and
#: ``rudder_rate`` (added with the ``band`` reward, issue 11) are 0 unless their
#: weights are set.
REWARD_TERMS: tuple[str, ...] = ("depth", "pitch", "effort", "termination", "team_depth",
                                 "rudder_rate")
#: The terms every reward has; the infos report the two others only when their weight is
#: non-zero (``RewardWeights.has_extra_terms``), so the default infos are unchanged.
BASE_REWARD_TERMS: tuple[str, ...] = REWARD_TERMS[:4]
#: Values of the config key ``reward_model``: the cost of the depth terms.
REWARD_MODELS: tuple[str, ...] = ("saturating", "band")

# Rows of the result table (StepResult.table, each (B, N)): the reward after team
# mixing, the individual reward, the signed weighted terms (REWARD_TERMS order) and the
# coordinated errors of the true states.
ROW_REWARD = 0
ROW_INDIVIDUAL = 1
ROW_TERM_DEPTH = 2
ROW_TERM_PITCH = 3
ROW_TERM_EFFORT = 4
ROW_TERM_TERMINATION = 5
ROW_TERM_TEAM_DEPTH = 6
ROW_TERM_RUDDER_RATE = 7
ROW_Z_TILDE = 8
ROW_PITCH_ERROR = 9
#: Row names of the result table.
RESULT_ROWS: tuple[str, ...] = ("reward", "individual", *REWARD_TERMS, "z_tilde",
                                "pitch_error")
assert RESULT_ROWS.index("z_tilde") == ROW_Z_TILDE
#: Rows zeroed by a reset (the outcome of the step; the errors are the new state's).
ROWS_OUTCOME_END = ROW_TERM_RUDDER_RATE + 1

#: Cap of :func:`band_cost` (reached only at ~40 depth scales or by a NaN of a
#: diverged world, which terminates): keeps a step cost finite.
BAND_COST_CAP = 10.0


def saturating_cost(y: float) -> float:
    """Step cost ``c(y) = y / (1 + y)`` of a squared, normalised error ``y >= 0``.

    Quadratic near 0, < 1 everywhere (a bounded step cost); written as ``1 - 1 / (1 + y)``
    and capped at 1, so that the NaN of a diverged world costs 1.  Plain arithmetic:
    the numpy path calls it on arrays, the fused kernel on scalars (jitted).
    """
    return np.fmin(1.0 - 1.0 / (1.0 + y), 1.0)


def band_cost(e: np.ndarray | float, band: float, scale: float) -> np.ndarray:
    """Non-saturating depth cost of an error ``e`` [m] (the ``band`` reward model).

    ``c(e) = (log(1 + |e| / band) + |e| / scale) / (log(1 + scale / band) + 1)``,
    capped at :data:`BAND_COST_CAP` (a NaN costs the cap).  ``band`` is the benchmark's
    settling band (0.2 m): the log part has slope ``1 / band`` at 0, so an offset of a
    few band widths is far from free (c(1 m) = 0.47 where the saturating cost of the
    5 m scale gives 0.04); the linear part keeps a gradient at large errors, where the
    log flattens.  Normalised so that ``c(scale) = 1`` (a step at the depth scale costs
    as much as the saturating cost's ceiling), so the weights keep their meaning.
    """
    a = np.abs(e)
    return np.fmin((np.log1p(a / band) + a / scale) / (math.log1p(scale / band) + 1.0),
                   BAND_COST_CAP)


def _finite(name: str, value: object, low: float = 0.0) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name}: expected a real number, got {value!r}")
    v = float(value)
    if not (math.isfinite(v) and v >= low):
        raise ValueError(f"{name}: must be a finite number >= {low:g}, got {value!r}")
    return v


@dataclass(frozen=True)
class RewardWeights:
    """Weights of the per-agent reward terms (all finite and >= 0).

    ``depth``, ``pitch``, ``effort`` multiply per-step costs in [0, 1] (see
    :func:`saturating_cost`); ``termination`` is a one-off penalty on the step that
    ends the episode early.  The default 200 exceeds the discounted worst-case cost of
    carrying on, (1 + 0.25 + 0.05) / (1 - 0.99) = 130, so that for discount factors up
    to about 0.993 crashing never pays.

    ``team_depth`` (default 0: off) weighs the team term, the mean depth cost of the
    absolute errors ``z_j - z_d`` of the leader-aware vehicles (a*_j0 > 0), given to
    every vehicle: the coordinated errors alone are zero for a fleet that agrees on a
    wrong depth, only the vehicles that hear v0 see the offset, and this term carries it
    to all.  ``rudder_rate`` (default 0: off) weighs ``|delta_k - delta_{k-1}| /
    delta_max`` (in [0, 2]), the per-step share of the rudder's total variation that
    the benchmark reports: it makes a chattering rudder cost.
    """

    depth: float = 1.0
    pitch: float = 0.25
    effort: float = 0.05
    termination: float = 200.0
    team_depth: float = 0.0
    rudder_rate: float = 0.0

    @property
    def has_extra_terms(self) -> bool:
        """Whether the team_depth or rudder_rate term is on (the infos then report them)."""
        return self.team_depth != 0.0 or self.rudder_rate != 0.0

    def __post_init__(self) -> None:
        for f in dataclasses.fields(self):
            object.__setattr__(self, f.name,
                               _finite(f"reward_weights[{f.name!r}]", getattr(self, f.name)))

    @classmethod
    def from_spec(cls, spec: object) -> RewardWeights:
        """A RewardWeights, or a mapping of some weights (the others keep their defaults)."""
        if spec is None:
            return cls()
        if isinstance(spec, RewardWeights):
            return spec
        if not isinstance(spec, Mapping):
            raise TypeError(
                f"reward_weights: expected a dict with keys {list(REWARD_TERMS)}, got {spec!r}"
            )
        unknown = sorted(str(k) for k in set(spec) - set(REWARD_TERMS))
        if unknown:
            raise TypeError(
                f"reward_weights: unknown key(s) {unknown}; allowed: {list(REWARD_TERMS)}"
            )
        return cls(**dict(spec))

    def as_dict(self) -> dict[str, float]:
        return {name: getattr(self, name) for name in REWARD_TERMS}


@dataclass(frozen=True)
class TaskParams:
    """The numbers of the task that are not the physics: limits, error scales, weights.

    ``max_depth`` [m] and ``max_pitch`` [rad]: termination limits; ``depth_error_scale``
    [m] and ``pitch_error_scale`` [rad]: normalisation of the coordinated errors in the
    reward; ``weights``; ``team``: the team mix ``r_i <- (1 - team) r_i + team mean_j r_j``;
    ``reward_model``: one of :data:`REWARD_MODELS` (the cost of the depth terms:
    :func:`saturating_cost` of ``(e / depth_error_scale)^2`` or :func:`band_cost` with
    ``depth_band`` [m]).  Built by :class:`~.core.FleetCore` from the validated config.
    """

    max_depth: float
    max_pitch: float
    depth_error_scale: float
    pitch_error_scale: float
    weights: RewardWeights
    team: float
    reward_model: str = "saturating"
    depth_band: float = 0.2

    @property
    def extended(self) -> bool:
        """True when the reward uses more than the fused kernel's terms: the band cost or
        a non-zero ``team_depth`` / ``rudder_rate`` weight (then both backends compute
        the reward with :func:`write_rewards`)."""
        w = self.weights
        return self.reward_model != "saturating" or w.team_depth != 0.0 \
            or w.rudder_rate != 0.0

    def depth_cost(self, e: np.ndarray) -> np.ndarray:
        """The step cost of depth errors ``e`` [m] under :attr:`reward_model`."""
        if self.reward_model == "band":
            return band_cost(e, self.depth_band, self.depth_error_scale)
        y: Any = np.square(e / self.depth_error_scale)  # saturating_cost is typed for scalars
        return np.asarray(saturating_cost(y))


def termination_codes(x: np.ndarray, params: TaskParams) -> np.ndarray:
    """The :class:`Termination` code of every world, shape (B,) int8, from the TRUE states
    ``x`` (B, N, 6); the largest code that holds wins."""
    z, th = x[..., Z], x[..., THETA]
    code = (np.abs(th) > params.max_pitch).any(axis=-1).astype(np.int8) * Termination.MAX_PITCH
    np.maximum(code, Termination.MAX_DEPTH * (z > params.max_depth).any(axis=-1), out=code,
               casting="unsafe")
    np.maximum(code, Termination.SURFACE * (z < 0.0).any(axis=-1), out=code, casting="unsafe")
    np.maximum(code, Termination.NON_FINITE * ~np.isfinite(x).all(axis=(-1, -2)), out=code,
               casting="unsafe")
    return code


def write_rewards(table: np.ndarray, params: TaskParams, rudder_ratio: np.ndarray,
                  terminated: np.ndarray, *, depth_error: np.ndarray | None = None,
                  leader: np.ndarray | None = None,
                  rudder_change: np.ndarray | None = None) -> None:
    """Fill the reward rows of a result ``table`` (len(RESULT_ROWS), B, N) in place.

    Reads the coordinated errors from the rows ``ROW_Z_TILDE`` / ``ROW_PITCH_ERROR``
    (true states); ``rudder_ratio`` (B, N): actual rudder / rudder limit; ``terminated``
    (B,) bool.  Per agent: ``-w_depth c_z(z_tilde) - w_pitch c((e / pitch_scale)^2) -
    w_effort ratio^2 - w_termination [terminated] - w_team_depth mean_{j leader-aware}
    c_z(z_j - z_d) - w_rudder_rate |rudder_change|`` with ``c`` = :func:`saturating_cost`
    and ``c_z`` = :meth:`TaskParams.depth_cost`; then the team mix.

    The last two terms need (when their weights are not 0) ``depth_error`` (B, N): the
    true ``z - z_d`` [m]; ``leader`` (N,) bool: the vehicles that hear v0 in the nominal
    graph; ``rudder_change`` (B, N): ``(delta_k - delta_{k-1}) / delta_max`` of the
    actual rudder over the step.
    """
    w = params.weights
    yp = np.square(table[ROW_PITCH_ERROR] / params.pitch_error_scale)
    # + 0.0: no -0.0 in a reward
    table[ROW_TERM_DEPTH] = -w.depth * params.depth_cost(table[ROW_Z_TILDE]) + 0.0
    table[ROW_TERM_PITCH] = -w.pitch * saturating_cost(yp) + 0.0
    # |ratio| <= 1 after the actuator; the cap only turns the NaN of a diverged world
    # (a NaN action on the public core) into the largest cost, as saturating_cost does
    table[ROW_TERM_EFFORT] = -w.effort * np.fmin(np.square(rudder_ratio), 1.0) + 0.0
    table[ROW_TERM_TERMINATION] = (-w.termination * terminated + 0.0)[:, None]
    if w.team_depth != 0.0:
        if depth_error is None or leader is None:
            raise ValueError("write_rewards: team_depth needs depth_error and leader")
        cost = params.depth_cost(depth_error[:, np.asarray(leader, dtype=bool)])
        table[ROW_TERM_TEAM_DEPTH] = (-w.team_depth * cost.mean(axis=-1) + 0.0)[:, None]
    else:
        table[ROW_TERM_TEAM_DEPTH] = 0.0
    if w.rudder_rate != 0.0:
        if rudder_change is None:
            raise ValueError("write_rewards: rudder_rate needs rudder_change")
        # a NaN rudder (a diverged world, which terminates) costs the largest change, 2
        table[ROW_TERM_RUDDER_RATE] = -w.rudder_rate * np.fmin(np.abs(rudder_change), 2.0) \
            + 0.0
    else:
        table[ROW_TERM_RUDDER_RATE] = 0.0
    ind = table[ROW_INDIVIDUAL]
    np.add(table[ROW_TERM_DEPTH], table[ROW_TERM_PITCH], out=ind)
    ind += table[ROW_TERM_EFFORT]
    ind += table[ROW_TERM_TERMINATION]
    ind += table[ROW_TERM_TEAM_DEPTH]
    ind += table[ROW_TERM_RUDDER_RATE]
    if params.team == 0.0:
        table[ROW_REWARD] = ind
    else:
        team = ind.mean(axis=-1, keepdims=True)
        table[ROW_REWARD] = (1.0 - params.team) * ind + params.team * team


# ---------------------------------------------------------------------- memory
#: Values of the config key ``observation_memory``: none, the integral of the observed
#: coordinated error, or that integral and low-passed copies of the error
#: (:data:`LOWPASS_OMEGA`).
OBSERVATION_MEMORIES: tuple[str, ...] = ("none", "integral", "integral_lowpass")
#: Bandwidths [rad/s] of the ``integral_lowpass`` memory's filters: critically damped
#: second-order low-passes of the observed coordinated error, 0 at reset
#: (:func:`step_lowpass`).  Why: a teacher with a reference filter (the pitch filter
#: (26) of :mod:`auv_coord_env.control.smooth`) acts on a state the observation does not
#: carry, so a memoryless clone gets labels that disagree on the states it visits; a
#: low-pass of the error at the filter's bandwidth tells it how far the reference has
#: come since the error changed (``docs/training.md``, "Why the clone's rudder is rough").
LOWPASS_OMEGA: tuple[float, ...] = (0.33,)
#: Conditional integration of the memory: the integral holds while the observed
#: coordinated error exceeds this [m] (the PID's ``integral_zone``: far from the set
#: point integrating only stores overshoot).
MEMORY_ZONE = 1.0
#: Clamp of the memory [m s] (anti-windup; ~1.5x what the PID's integral limit
#: 0.1 m/s is at its gain k_i, so the clamp is not what limits a teacher's integral).
MEMORY_LIMIT = 50.0


def observed_depth_error(layout: ObservationLayout, obs: np.ndarray) -> np.ndarray:
    """The coordinated depth error ``z_i - sum_j a_ij z_j`` (eq. (15)) each agent computes
    from its own observation (measured depth, leader block, slots), shape obs.shape[:-1].

    What the ``integral`` memory integrates: the agent's own view, faults included
    (delayed, lost or noisy data), not the true state of the reward.
    """
    z_ref, _ = coordinated_depth_reference(layout.inbox(obs))
    return np.asarray(obs[..., OBS_DEPTH]) - z_ref


def memory_size(kind: str) -> int:
    """Number of memory floats in the observation of ``observation_memory = kind``."""
    if kind not in OBSERVATION_MEMORIES:
        raise ValueError(f"observation_memory: must be one of {list(OBSERVATION_MEMORIES)}, "
                         f"got {kind!r}")
    return {"none": 0, "integral": 1}.get(kind, 1 + 2 * len(LOWPASS_OMEGA))


def step_lowpass(state: np.ndarray, error: np.ndarray, dt: float,
                 omega: tuple[float, ...] = LOWPASS_OMEGA) -> np.ndarray:
    """One step of the ``integral_lowpass`` memory's filters, in place.

    ``state`` (..., F, 2): per filter f the output y and its rate; ``error`` (...,) the
    observed coordinated error, held over the step.  Each filter is ``y'' = w^2 (e - y)
    - 2 w y'`` (``w = omega[f]``), stepped exactly as the filter (26)
    (:func:`~auv_coord_env.control.smc.critically_damped_step`).  Its impulse response
    ``w^2 t e^(-w t)`` is positive with unit area, so y is a weighted average of past
    errors.  A non-finite error (a diverged world) leaves the state unchanged.
    """
    e = np.asarray(error, dtype=float)[..., None]
    ok = np.isfinite(e)
    y, rate = critically_damped_step(state[..., 0], state[..., 1], np.where(ok, e, 0.0),
                                     np.asarray(omega, dtype=float), dt)
    state[..., 0] = np.where(ok, y, state[..., 0])
    state[..., 1] = np.where(ok, rate, state[..., 1])
    return state


def integrate_memory(memory: np.ndarray, error: np.ndarray, dt: float) -> np.ndarray:
    """One step of the ``integral`` memory, in place: ``I += dt e`` where ``|e| <=``
    :data:`MEMORY_ZONE` (conditional integration), then ``|I| <=`` :data:`MEMORY_LIMIT`.
    A non-finite error (a diverged world) leaves ``I`` unchanged."""
    ok = np.abs(error) <= MEMORY_ZONE  # False for NaN
    memory += np.where(ok, dt * np.where(ok, error, 0.0), 0.0)
    np.clip(memory, -MEMORY_LIMIT, MEMORY_LIMIT, out=memory)
    return memory


# ------------------------------------------------------------------ the layout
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
    9 + K*S                 integral memory (only with ``memory >= 1``)  m s     [-50, 50]
    9 + K*S + 1 + 2f        low-pass f of the error (``memory > 1``)    m        (-inf, inf)
    9 + K*S + 2 + 2f        its rate                                    m/s      (-inf, inf)
    ======================  ==========================================  =======  ==========

    ``S = 7 + M`` is :attr:`slot_dim`, ``obs_dim = 9 + K * S + memory``.  The memory
    (config key ``observation_memory``, issue 11; :func:`memory_size` floats) is the
    agent's integral of its observed coordinated depth error (``integral``:
    :func:`observed_depth_error`, conditional integration: :func:`integrate_memory`)
    and, with ``integral_lowpass``, the output and rate of each low-pass of that error
    (:data:`LOWPASS_OMEGA`, :func:`step_lowpass`), all 0 at reset.  The memory comes
    last (:attr:`memory_slice`; the integral at :attr:`memory_index`), so every other
    index is the same with or without it.  Invalid
    (padding) slots are all zero.  Slot k of vehicle i always holds the same
    sender (its k-th follower in-neighbour in increasing index order).
    The indices are the module constants ``OBS_*`` and ``SLOT_*``.
    """

    n_slots: int  # K
    message_dim: int  # M
    memory: int = 0  # number of memory floats (0; 1: the integral; 1 + 2F: and F low-passes)

    # own sensors
    DEPTH: ClassVar[int] = OBS_DEPTH
    PITCH: ClassVar[int] = OBS_PITCH
    PITCH_RATE: ClassVar[int] = OBS_PITCH_RATE
    HEAVE: ClassVar[int] = OBS_HEAVE
    SURGE: ClassVar[int] = OBS_SURGE
    # leader block
    LEADER_CONNECTED: ClassVar[int] = OBS_LEADER_CONNECTED
    LEADER_WEIGHT: ClassVar[int] = OBS_LEADER_WEIGHT
    DESIRED_DEPTH: ClassVar[int] = OBS_DESIRED_DEPTH
    DESIRED_DEPTH_RATE: ClassVar[int] = OBS_DESIRED_DEPTH_RATE
    OWN: ClassVar[slice] = slice(OBS_DEPTH, OBS_LEADER_CONNECTED)
    LEADER: ClassVar[slice] = slice(OBS_LEADER_CONNECTED, OBS_SLOTS_START)
    SLOTS_START: ClassVar[int] = OBS_SLOTS_START
    # offsets inside one slot
    SLOT_VALID: ClassVar[int] = SLOT_VALID
    SLOT_WEIGHT: ClassVar[int] = SLOT_WEIGHT
    SLOT_AGE: ClassVar[int] = SLOT_AGE
    SLOT_DEPTH: ClassVar[int] = SLOT_DEPTH
    SLOT_DEPTH_RATE: ClassVar[int] = SLOT_DEPTH_RATE
    SLOT_PITCH: ClassVar[int] = SLOT_PITCH
    SLOT_PITCH_RATE: ClassVar[int] = SLOT_PITCH_RATE
    SLOT_MESSAGE: ClassVar[int] = SLOT_MESSAGE  # first message float
    SLOT_BASE_DIM: ClassVar[int] = SLOT_MESSAGE

    OWN_NAMES: ClassVar[tuple[str, ...]] = (
        "depth", "pitch", "pitch_rate", "heave", "surge",
        "leader_connected", "leader_weight", "desired_depth", "desired_depth_rate",
    )
    SLOT_NAMES: ClassVar[tuple[str, ...]] = (
        "valid", "weight", "age", "depth", "depth_rate", "pitch", "pitch_rate",
    )

    def __post_init__(self) -> None:
        for name in ("n_slots", "message_dim", "memory"):
            v = getattr(self, name)
            if isinstance(v, bool) or not isinstance(v, (int, np.integer)) or v < 0:
                raise ValueError(f"{name}: must be an integer >= 0, got {v!r}")
        if self.memory and self.memory % 2 == 0:
            raise ValueError(f"memory: must be 0 or 1 + 2F (the integral and F low-passes), "
                             f"got {self.memory}")

    @property
    def slot_dim(self) -> int:
        """S = 7 + M floats per neighbour slot."""
        return self.SLOT_BASE_DIM + self.message_dim

    @property
    def obs_dim(self) -> int:
        """9 + K * S + memory."""
        return self.SLOTS_START + self.n_slots * self.slot_dim + self.memory

    @property
    def memory_index(self) -> int:
        """Index of the ``integral`` memory (the first memory float); IndexError without
        memory."""
        if not self.memory:
            raise IndexError("memory_index: this layout has no memory (memory=0)")
        return self.obs_dim - self.memory

    @property
    def n_lowpass(self) -> int:
        """Number of low-pass filters in the memory (``integral_lowpass``: F; else 0)."""
        return (self.memory - 1) // 2 if self.memory else 0

    @property
    def memory_slice(self) -> slice:
        """All memory floats (empty without memory): the integral, then per low-pass
        its output and rate."""
        return slice(self.obs_dim - self.memory, self.obs_dim)

    @property
    def slots(self) -> slice:
        """All neighbour slots, ``obs[..., layout.slots]`` has K * S entries."""
        return slice(self.SLOTS_START, self.SLOTS_START + self.n_slots * self.slot_dim)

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
        ) + self.memory_names

    @property
    def memory_names(self) -> tuple[str, ...]:
        """``("integral", "lowpass0", "lowpass0_rate", ...)``, as many as :attr:`memory`."""
        filters = tuple(n for f in range(self.n_lowpass)
                        for n in (f"lowpass{f}", f"lowpass{f}_rate"))
        return (("integral",) + filters)[:self.memory]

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
        if self.memory:
            both[:, self.memory_index] = (-MEMORY_LIMIT, MEMORY_LIMIT)
        return both[0].copy(), both[1].copy()

    # ------------------------------------------------------------ encoding
    def encode(self, own: np.ndarray, connected: np.ndarray, inbox: Inbox) -> np.ndarray:
        """Observations (..., obs_dim) from the (measured) own states and the inbox.

        ``own`` (..., 6): plant states in :data:`auv_coord_env.dynamics.plant.STATE_NAMES`
        order; ``connected`` (...,): the leader flag; ``inbox`` the delivery of
        :class:`~auv_coord_env.comms.SlotTable` or the fault network.  A non-finite
        value (only in a world that diverged, which terminates) becomes 0, so that the
        observation stays in its space.
        """
        obs = np.empty(own.shape[:-1] + (self.obs_dim,))
        obs[..., OBS_DEPTH] = own[..., Z]
        obs[..., OBS_PITCH] = own[..., THETA]
        obs[..., OBS_PITCH_RATE] = own[..., Q]
        obs[..., OBS_HEAVE] = own[..., W]
        obs[..., OBS_SURGE] = own[..., U]
        obs[..., OBS_LEADER_CONNECTED] = connected
        obs[..., OBS_LEADER_WEIGHT] = inbox.leader_weight
        obs[..., OBS_DESIRED_DEPTH] = inbox.leader_depth
        obs[..., OBS_DESIRED_DEPTH_RATE] = inbox.leader_depth_rate
        if self.n_slots:
            s = self.slot_view(obs)
            s[..., SLOT_VALID] = inbox.valid
            s[..., SLOT_WEIGHT] = inbox.weight
            s[..., SLOT_AGE] = inbox.age
            s[..., SLOT_DEPTH] = inbox.depth
            s[..., SLOT_DEPTH_RATE] = inbox.depth_rate
            s[..., SLOT_PITCH] = inbox.pitch
            s[..., SLOT_PITCH_RATE] = inbox.pitch_rate
            s[..., SLOT_MESSAGE:] = inbox.message
        if self.memory:
            obs[..., self.memory_slice] = 0.0  # the core writes its memory here
        if not np.isfinite(obs).all():
            np.nan_to_num(obs, copy=False, nan=0.0, posinf=0.0, neginf=0.0)
        return obs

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
