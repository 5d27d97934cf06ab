"""Imperfect communication for coordinated depth control: delay, loss, rate limits, switching.

Wang & Zhang (2018) assume "the topology between the AUVs is fixed and there are
no communication delays" and leave "dynamic changing topologies, time delays, and
data dropouts" to future work (Sec. 5).  :class:`Network` models these effects and
produces the same :class:`~auv_coord_env.comms.Inbox` as the ideal
:meth:`SlotTable.deliver <auv_coord_env.comms.SlotTable.deliver>`, so controllers
and environments use it unchanged: call :meth:`Network.reset` once per episode
and :meth:`Network.deliver` once per control step.  Pure numpy; batched over
``B`` worlds (any ``batch_shape``), ``N`` vehicles and ``K`` slots.

Terms
-----
*step* ``n``
    The number of :meth:`Network.deliver` calls since the world was reset
    (``n = 0`` at the first call).  Delays, message periods and ages count
    steps; ``t`` is only used to look up a :class:`TopologySchedule`.
*link*
    One (world, receiver ``i``, slot ``k``) with sender ``source[i, k]``, or
    one (world, receiver ``i``) link from the virtual leader v0.  The slot
    layout is that of ``SlotTable.from_graph`` built over the *union* of every
    edge that can ever exist (the base graph and all schedule graphs), so it is
    fixed for the whole episode and a vehicle always finds a neighbour in the
    same slot (:attr:`Network.slots`).
*packet*
    What a follower sends at a step: its depth, depth rate, pitch, pitch rate
    and message (``comms``); the leader's packet is ``(z_d, z_d_dot)``.

Semantics (in the order they are applied at every step ``n``)
------------------------------------------------------------
1. **Topology.**  The set of working links is determined.  A schedule
   (``TopologySchedule(switches=...)``) selects the graph of the last entry with
   ``t >= t_switch`` (a slack of ``1e-9 dt`` absorbs ``t = n dt`` rounding); the
   graph passed to :class:`Network` is active before the first switch.  A Markov
   model (``p_fail``, ``p_recover``) keeps an up/down state per union edge and
   per world: at every step ``n >= 1`` an up link fails with probability
   ``p_fail`` and a down link recovers with ``p_recover``; all links are up at
   ``n = 0``.  The long-run fraction of time a link is up is
   ``p_recover / (p_fail + p_recover)``.  Leader links follow the schedule's
   graphs (column 0 of ``A*``) and fail in the Markov model only with
   ``include_leader=True``.  Both mechanisms may be combined (a link works when
   the current graph has it *and* its Markov state is up).
   **A link that is down carries nothing:** packets in flight on it are lost and
   the receiver's held packet from it is discarded, so after a recovery the slot
   is refilled by the first packet sent after the recovery (never by data from
   before the outage).
2. **Transmission and message rate.**  A follower ``j`` (0-based) transmits
   only at steps with ``n % message_period_steps == phase_j``: ``phase_j = 0``
   for all (default) or, with ``staggered_phases=True``,
   ``phase_j = j % message_period_steps`` (a TDMA-like round robin, as acoustic
   modems share the channel).  On other steps it sends nothing.  A packet is
   put on every working out-link of its sender.
3. **Loss.**  Each packet on each link is lost independently with
   ``loss_probability`` (Bernoulli) and, with ``gilbert_elliott``, with the loss
   probability of the link's two-state Markov chain (good/bad, advanced once
   per step before the draw; initial state drawn from its stationary
   distribution at reset).  Both together: lost with
   ``1 - (1 - p)(1 - p_state)``.  The stationary Gilbert-Elliott loss is
   ``(p_gb loss_in_bad + p_bg loss_in_good) / (p_gb + p_bg)`` and, with
   ``loss_in_bad = 1, loss_in_good = 0``, a burst lasts ``1 / p_bg`` steps on
   average (:class:`GilbertElliott`).  A lost packet never arrives.
4. **Delay.**  A packet sent at step ``n`` on link ``j -> i`` arrives at step
   ``n + delay_steps + D_ij + J`` with ``D_ij = link_delay_steps[i][j]`` the
   link's own fixed delay (0 when ``link_delay_steps`` is None) and ``J``
   uniform in ``{0, .., delay_jitter_steps}`` drawn per packet and link; delay
   0 arrives in the same step (as the ideal delivery).  Packets live in a ring
   buffer of ``max_delay_steps + 1`` send steps per world.  With jitter packets may
   arrive out of order: the receiver keeps the NEWEST by send time, a late
   older packet is dropped.
5. **Hold.**  A receiver holds the last (newest) packet from each link
   (zero-order hold) and uses it until a newer one arrives; ``age`` is the time
   since that packet was SENT, ``(n - n_sent) dt`` (0 without faults, ``k dt``
   with a delay of ``k`` steps).  A held packet older than ``max_age`` [s]
   (default ``inf``) is not used.  A slot with no usable packet (none arrived
   yet, link down, too old, padding) has ``valid False``, ``weight 0`` and
   zero data and age (``age`` is meaningful only where ``valid``).
6. **Weights.**  The paper's normalised adjacency over the links that
   currently deliver usable data: with ``a*_ij`` the current graph's entries,
   ``weight_k = a*_ik / (sum_usable a*_ij + a*_i0 [leader usable])`` and
   ``leader_weight = a*_i0 [leader usable] / (same)``, so a receiver's weights
   sum to 1 (for 0/1 graphs: ``1 / (n_valid + leader_valid)``).  Renormalising
   keeps ``z_ref = sum_j a_ij z_j`` a convex combination of real depths; the
   alternative (zeroing a missing term without renormalising) would pull
   ``z_ref`` towards 0 m, i.e. steer the vehicle to the surface.  When every link
   of a receiver is usable the weights are *exactly* ``A`` of the graph, so with
   all faults off and a static topology ``deliver`` equals
   ``SlotTable.deliver`` bit for bit.
7. **Start-up and isolation** (safety decisions).
   *Initial handshake* (``initial_handshake=True``, default): at step 0 after a
   reset every working link delivers the step-0 packet at once, without delay,
   loss or rate limit (the vehicles exchange their states before the mission
   starts, e.g. at the surface), so every receiver has data from step 0 on.
   *Isolation*: a receiver with no usable input at all (every link down, all
   held packets older than ``max_age``, or nothing received yet) would get
   all-zero weights, ``z_ref = 0`` and dive to the surface.  With
   ``isolation="hold"`` (default) it instead keeps its last non-empty inbox
   (weights, valid flags, data and leader part frozen, ages still growing) with
   the depth rates (the neighbours' ``depth_rate`` and ``leader_depth_rate``)
   set to 0: it holds its last reference depth ``z_ref`` (a depth hold, the usual
   lost-communication behaviour).  Keeping the frozen rates would feed a stale
   ``z_ref_dot`` forward and the vehicle would drift at it (without bound once
   ``|z_ref_dot| > lambda_z phi_z``).  The pitch fields and messages stay as
   last received (their meaning is the controller's).  A receiver that never
   had any input gets zeros.
   ``isolation="zero"`` delivers the all-zero inbox (for studies of the raw
   effect).  ``status()["isolated"]`` marks such receivers every step.
   *Disconnection*: a vehicle without a directed path from v0 over the working
   links (step 1; losses do not count) is reported in
   ``status()["disconnected"]``; it keeps following its neighbours' held
   (ageing) data, or its frozen inbox when isolated.
8. **The leader link** is ideal by default (``leader_faults=False``): v0 is the
   mission's desired state, known to the vehicles (pre-programmed or broadcast by
   a support vessel); it still follows the topology.  With
   ``leader_faults=True`` links from v0 suffer the same delay, loss and rate
   limit (v0 transmits at phase 0); the age of the held leader packet is
   ``status()["leader_age"]`` (the Inbox has no field for it).

Randomness: every draw comes from the ``numpy.random.Generator`` given to
:meth:`Network.reset`, in a fixed order and with fixed shapes per step, so the
same seed gives the same sequence; a fault-free static network draws nothing.
"""

from __future__ import annotations

import dataclasses
import math
import operator
from dataclasses import dataclass, field
from typing import Any, Literal

import numpy as np
from numpy.typing import ArrayLike

from ..comms import Inbox, SlotTable
from ..graph import CommGraph, validate_adjacency
from ..streams import Streams, as_streams, is_streams
from ..validation import check_keys, prefixed

__all__ = ["GilbertElliott", "LinkFaults", "Network", "TopologySchedule"]

# Arrival step of a packet that never arrives (lost, not sent, or cut).
_NEVER = np.iinfo(np.int64).max
# Largest ring buffer (delay_steps + delay_jitter_steps): guards against typos
# that would allocate (B, D, N, K) arrays of absurd size.
_MAX_DELAY_STEPS = 100_000
# Field index of the depth rate in a follower packet (depth, depth_rate, pitch,
# pitch_rate, message...).
_DEPTH_RATE = 1
# Slack on schedule times, in units of dt, so that t = n * dt computed in
# floating point switches at the intended step.
_SWITCH_SLACK = 1e-9


# ------------------------------------------------------------------ validation
def _int_param(value: object, name: str, minimum: int, maximum: int | None = None) -> int:
    if isinstance(value, bool):
        raise TypeError(f"{name}: must be an integer, got {value!r}")
    try:
        v = operator.index(value)  # type: ignore[arg-type]
    except TypeError:
        raise TypeError(f"{name}: must be an integer, got {value!r}") from None
    hi = "" if maximum is None else f", <= {maximum}"
    if v < minimum or (maximum is not None and v > maximum):
        raise ValueError(f"{name}: must be an integer >= {minimum}{hi}, got {v}")
    return int(v)


def _link_delay_table(value: object) -> tuple[tuple[int, ...], ...] | None:
    """``link_delay_steps`` as a tuple of tuples of ints >= 0 (square), or None."""
    if value is None:
        return None
    name = "link_delay_steps"
    try:
        rows = [list(r) for r in value]  # type: ignore[attr-defined]
    except TypeError:
        raise TypeError(f"{name}: must be None or a square table (list of lists) of "
                        f"integers >= 0, got {value!r}") from None
    n = len(rows)
    if n < 2 or any(len(r) != n for r in rows):
        raise ValueError(f"{name}: must be a square (N+1) x (N+1) table with N >= 1 "
                         f"(row = receiver, column = sender, node 0 = v0), got row lengths "
                         f"{[len(r) for r in rows]}")
    return tuple(
        tuple(_int_param(v, f"{name}[{i}][{j}]", 0, _MAX_DELAY_STEPS) for j, v in enumerate(r))
        for i, r in enumerate(rows)
    )


def _prob_param(value: object, name: str) -> float:
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name}: must be a probability (a float in [0, 1]), got {value!r}")
    v = float(value)
    if not 0.0 <= v <= 1.0:  # also rejects NaN
        raise ValueError(f"{name}: must be a probability in [0, 1], got {value!r}")
    return v


def _bool_param(value: object, name: str) -> bool:
    if not isinstance(value, (bool, np.bool_)):
        raise TypeError(f"{name}: must be True or False, got {value!r}")
    return bool(value)


@dataclass(frozen=True)
class GilbertElliott:
    """Bursty packet loss: a two-state (good/bad) Markov chain per link.

    p_good_to_bad, p_bad_to_good [1/step]: transition probabilities per step,
    each in [0, 1], not both 0.  loss_in_good, loss_in_bad: loss probability of
    a packet in each state, in [0, 1] (default 0 and 1: the classic Gilbert
    model, where losses come in bursts of mean length ``1 / p_bad_to_good``).
    """

    p_good_to_bad: float
    p_bad_to_good: float
    loss_in_good: float = 0.0
    loss_in_bad: float = 1.0

    def __post_init__(self) -> None:
        for name in ("p_good_to_bad", "p_bad_to_good", "loss_in_good", "loss_in_bad"):
            object.__setattr__(self, name, _prob_param(getattr(self, name), name))
        if self.p_good_to_bad + self.p_bad_to_good == 0.0:
            raise ValueError(
                "p_good_to_bad, p_bad_to_good: at least one must be > 0 (both 0 freeze the "
                "chain in its initial state and it has no stationary distribution)"
            )

    @classmethod
    def from_spec(cls, spec: object) -> GilbertElliott:
        """A GilbertElliott, or a dict of its fields (what a YAML file holds)."""
        if isinstance(spec, GilbertElliott):
            return spec
        name = "link_faults.gilbert_elliott"
        d = check_keys(name, spec, [f.name for f in dataclasses.fields(cls)])
        missing = [k for k in ("p_good_to_bad", "p_bad_to_good") if k not in d]
        if missing:
            raise TypeError(f"{name}: missing key(s) {missing} (required: p_good_to_bad, "
                            f"p_bad_to_good; optional: loss_in_good, loss_in_bad)")
        try:
            return cls(**d)
        except (TypeError, ValueError) as exc:
            raise prefixed(exc, name) from None

    def to_dict(self) -> dict[str, float]:
        return {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}

    @property
    def stationary_bad(self) -> float:
        """Long-run fraction of steps in the bad state, ``p_gb / (p_gb + p_bg)``."""
        return self.p_good_to_bad / (self.p_good_to_bad + self.p_bad_to_good)

    @property
    def stationary_loss(self) -> float:
        """Long-run loss ``(p_gb loss_bad + p_bg loss_good) / (p_gb + p_bg)``."""
        pgb, pbg = self.p_good_to_bad, self.p_bad_to_good
        return (pgb * self.loss_in_bad + pbg * self.loss_in_good) / (pgb + pbg)

    @property
    def mean_bad_steps(self) -> float:
        """Mean sojourn in the bad state, ``1 / p_bad_to_good`` steps (inf if 0)."""
        return math.inf if self.p_bad_to_good == 0.0 else 1.0 / self.p_bad_to_good


@dataclass(frozen=True)
class LinkFaults:
    """Faults of every follower link (and of the leader links with ``leader_faults``).

    All off by default (then :class:`Network` is the ideal delivery).

    delay_steps [steps]: fixed delay of every packet, integer >= 0.
    delay_jitter_steps [steps]: extra delay per packet, uniform in [0, jitter], integer >= 0.
    link_delay_steps [steps]: None, or a square (N+1) x (N+1) table of integers >= 0
        (row = receiver i, column = sender j, node 0 = v0, as ``A*``): the extra fixed
        delay of link j -> i, added to ``delay_steps``.  Column 0 (links from v0)
        must be 0 unless ``leader_faults``.  Stored as a tuple of tuples.
    loss_probability: independent (Bernoulli) loss per packet, in [0, 1].
    gilbert_elliott: bursty loss, a :class:`GilbertElliott` or None.
    message_period_steps [steps]: a vehicle transmits every k-th step, integer >= 1.
    staggered_phases: False: all transmit at ``n % k == 0``; True: vehicle j at
        ``n % k == j % k``.
    leader_faults: whether links from v0 suffer the same faults (default: ideal).
    max_age [s]: a held packet older than this is not used, >= 0 (default inf).
    initial_handshake: every working link delivers the step-0 packet at once.
    isolation: "hold" (keep the last non-empty inbox) or "zero" for a receiver
        with no usable input (see the module docstring, item 7).
    """

    delay_steps: int = 0
    delay_jitter_steps: int = 0
    link_delay_steps: tuple[tuple[int, ...], ...] | None = None
    loss_probability: float = 0.0
    gilbert_elliott: GilbertElliott | None = None
    message_period_steps: int = 1
    staggered_phases: bool = False
    leader_faults: bool = False
    max_age: float = math.inf
    initial_handshake: bool = True
    isolation: Literal["hold", "zero"] = "hold"

    def __post_init__(self) -> None:
        set_ = object.__setattr__
        set_(self, "delay_steps", _int_param(self.delay_steps, "delay_steps", 0, _MAX_DELAY_STEPS))
        set_(
            self,
            "delay_jitter_steps",
            _int_param(self.delay_jitter_steps, "delay_jitter_steps", 0, _MAX_DELAY_STEPS),
        )
        set_(self, "link_delay_steps", _link_delay_table(self.link_delay_steps))
        if self.link_delay_steps is not None and not self.leader_faults \
                and any(row[0] for row in self.link_delay_steps):
            raise ValueError(
                "link_delay_steps: column 0 (the links from v0) must be 0 unless "
                "leader_faults is true (the leader links are ideal by default)"
            )
        if self.max_delay_steps > _MAX_DELAY_STEPS:
            raise ValueError(
                f"delay_steps + delay_jitter_steps + max(link_delay_steps): must be <= "
                f"{_MAX_DELAY_STEPS}, "
                f"got {self.max_delay_steps}"
            )
        set_(self, "loss_probability", _prob_param(self.loss_probability, "loss_probability"))
        if self.gilbert_elliott is not None and not isinstance(
            self.gilbert_elliott, GilbertElliott
        ):
            raise TypeError(
                f"gilbert_elliott: must be a GilbertElliott or None, "
                f"got {type(self.gilbert_elliott).__name__}"
            )
        set_(
            self,
            "message_period_steps",
            _int_param(self.message_period_steps, "message_period_steps", 1),
        )
        for name in ("staggered_phases", "leader_faults", "initial_handshake"):
            set_(self, name, _bool_param(getattr(self, name), name))
        age = self.max_age
        if isinstance(age, bool) or not isinstance(age, (int, float, np.integer, np.floating)):
            raise TypeError(f"max_age: must be a number of seconds >= 0 (or inf), got {age!r}")
        if not float(age) >= 0.0:  # rejects NaN
            raise ValueError(f"max_age: must be >= 0 s (inf: never expire), got {age!r}")
        set_(self, "max_age", float(age))
        if self.isolation not in ("hold", "zero"):
            raise ValueError(f"isolation: must be 'hold' or 'zero', got {self.isolation!r}")

    @classmethod
    def from_spec(cls, spec: object) -> LinkFaults:
        """A LinkFaults, a dict of its fields (``gilbert_elliott`` a dict too; ``max_age``
        None means inf) or None (no fault); errors name ``link_faults.<key>``."""
        if spec is None:
            return cls()
        if isinstance(spec, LinkFaults):
            return spec
        kw = dict(check_keys("link_faults", spec, [f.name for f in dataclasses.fields(cls)]))
        if kw.get("gilbert_elliott") is not None:
            kw["gilbert_elliott"] = GilbertElliott.from_spec(kw["gilbert_elliott"])
        if "max_age" in kw and kw["max_age"] is None:
            kw["max_age"] = math.inf
        try:
            return cls(**kw)
        except (TypeError, ValueError) as exc:
            raise prefixed(exc, "link_faults") from None

    def to_dict(self) -> dict[str, Any]:
        """Plain-Python fields (YAML/JSON-friendly); :meth:`from_spec` rebuilds it."""
        out = {f.name: getattr(self, f.name) for f in dataclasses.fields(self)}
        if self.link_delay_steps is not None:
            out["link_delay_steps"] = [list(row) for row in self.link_delay_steps]
        if self.gilbert_elliott is not None:
            out["gilbert_elliott"] = self.gilbert_elliott.to_dict()
        return out

    @property
    def max_delay_steps(self) -> int:
        """Largest delay a packet can have: ``delay_steps + delay_jitter_steps`` plus the
        largest entry of ``link_delay_steps``."""
        extra = 0 if self.link_delay_steps is None else max(map(max, self.link_delay_steps))
        return self.delay_steps + self.delay_jitter_steps + extra

    @property
    def lossy(self) -> bool:
        """True when packets can be lost."""
        return self.loss_probability > 0.0 or self.gilbert_elliott is not None


def _as_adjacency(g: object, where: str) -> np.ndarray:
    if isinstance(g, CommGraph):
        return g.adjacency
    try:
        return validate_adjacency(g)  # type: ignore[arg-type]
    except ValueError as exc:
        raise ValueError(f"{where}: {exc}") from None


@dataclass(frozen=True, eq=False)
class TopologySchedule:
    """Switching topologies: a schedule of graphs and/or Markov link failures.

    switches: sequence of ``(t_switch [s], graph)``, times finite, >= 0 and
        strictly increasing; a graph is a :class:`CommGraph` or an ``(n+1, n+1)``
        adjacency ``A*`` (which, unlike a CommGraph, may leave vehicles without a
        path from v0).  Graph ``g`` is active for ``t >= t_switch``; the graph
        given to :class:`Network` is active before the first switch.  Stored as
        a tuple of ``(float, read-only array)``.
    p_fail, p_recover [1/step]: Markov failure/recovery probability of each edge
        per step, in [0, 1] (``p_fail = 0``: no Markov failures).
    include_leader: whether links from v0 fail in the Markov model too.
    """

    switches: tuple[tuple[float, np.ndarray], ...] = field(default=())
    p_fail: float = 0.0
    p_recover: float = 1.0
    include_leader: bool = False

    def __post_init__(self) -> None:
        try:
            entries = list(self.switches)
        except TypeError:
            raise TypeError(
                "switches: must be a sequence of (t_switch, graph) pairs"
            ) from None
        out: list[tuple[float, np.ndarray]] = []
        for idx, entry in enumerate(entries):
            try:
                t_sw, g = entry
            except (TypeError, ValueError):
                raise TypeError(
                    f"switches[{idx}]: must be a (t_switch, graph) pair, got {entry!r}"
                ) from None
            if isinstance(t_sw, bool) or not isinstance(
                t_sw, (int, float, np.integer, np.floating)
            ):
                raise TypeError(f"switches[{idx}]: t_switch must be a number, got {t_sw!r}")
            t_f = float(t_sw)
            if not (math.isfinite(t_f) and t_f >= 0.0):
                raise ValueError(f"switches[{idx}]: t_switch must be finite and >= 0 s, got {t_sw}")
            if out and t_f <= out[-1][0]:
                raise ValueError(
                    f"switches: times must be strictly increasing, got {out[-1][0]} then {t_f}"
                )
            adj = _as_adjacency(g, f"switches[{idx}]")
            if out and adj.shape != out[0][1].shape:
                raise ValueError(
                    f"switches[{idx}]: all graphs need the same shape, got {adj.shape} "
                    f"and {out[0][1].shape}"
                )
            out.append((t_f, adj))
        object.__setattr__(self, "switches", tuple(out))
        object.__setattr__(self, "p_fail", _prob_param(self.p_fail, "p_fail"))
        object.__setattr__(self, "p_recover", _prob_param(self.p_recover, "p_recover"))
        object.__setattr__(
            self, "include_leader", _bool_param(self.include_leader, "include_leader")
        )

    @classmethod
    def schedule(cls, switches: Any) -> TopologySchedule:
        """A schedule of graphs ``[(t_switch, graph), ...]`` (no Markov failures)."""
        return cls(switches=switches)

    @classmethod
    def markov(
        cls, p_fail: float, p_recover: float, *, include_leader: bool = False
    ) -> TopologySchedule:
        """Markov failure (``p_fail``) and recovery (``p_recover``) of every edge per step."""
        return cls(p_fail=p_fail, p_recover=p_recover, include_leader=include_leader)

    @property
    def is_markov(self) -> bool:
        return self.p_fail > 0.0

    @property
    def stationary_up(self) -> float:
        """Long-run fraction of time a link is up, ``p_recover / (p_fail + p_recover)``."""
        if self.p_fail == 0.0:
            return 1.0
        return self.p_recover / (self.p_fail + self.p_recover)


# -------------------------------------------------------------------- channel
class _Channel:
    """Ring buffer and zero-order hold for ``L`` links per world fed by ``S`` senders.

    ``content`` (B, D, S, F): the packet each sender sent at the buffered send
    step; ``arrival`` (B, D, L): step at which that packet reaches each link's
    receiver (``_NEVER``: lost / not sent / cut); ``sent_step`` (B, D).  The
    held packet per link is ``held`` (B, L, F) sent at ``held_step`` (B, L),
    ``-1`` for none.
    """

    #: The per-world arrays (leading axis B): what a masked delivery keeps for the others.
    STATE = ("content", "arrival", "sent_step", "held", "held_step")

    def __init__(self, batch: int, depth: int, src: np.ndarray, n_senders: int, n_fields: int):
        self.depth = depth
        self.src = src
        self.content = np.zeros((batch, depth, n_senders, n_fields))
        self.arrival = np.full((batch, depth, src.size), _NEVER, dtype=np.int64)
        self.sent_step = np.full((batch, depth), -1, dtype=np.int64)
        self.held = np.zeros((batch, src.size, n_fields))
        self.held_step = np.full((batch, src.size), -1, dtype=np.int64)
        self._bidx = np.arange(batch)

    def clear(self, mask: np.ndarray) -> None:
        self.content[mask] = 0.0
        self.arrival[mask] = _NEVER
        self.sent_step[mask] = -1
        self.held[mask] = 0.0
        self.held_step[mask] = -1

    def cut(self, down: np.ndarray) -> None:
        """Links ``down`` (B, L) lose their packets in flight and their held packet."""
        self.arrival[np.broadcast_to(down[:, None, :], self.arrival.shape)] = _NEVER
        self.held_step[down] = -1

    def push_and_collect(self, step: np.ndarray, packet: np.ndarray, arrival: np.ndarray) -> None:
        """Buffer this step's ``packet`` (B, S, F) with ``arrival`` (B, L), then update the hold."""
        slot = step % self.depth
        b = self._bidx
        self.content[b, slot] = packet
        self.arrival[b, slot] = arrival
        self.sent_step[b, slot] = step
        # newest send step among the arrived packets of each link; the ring
        # entry of send step s is s % depth, so no argmax is needed
        if self.depth == 1:
            best_step = np.where(self.arrival[:, 0] <= step[:, None], step[:, None], -1)
        else:
            best_step = np.where(
                self.arrival <= step[:, None, None], self.sent_step[:, :, None], -1
            ).max(axis=1)
        update = best_step > self.held_step
        if update.any():
            bi, li = np.nonzero(update)
            self.held[bi, li] = self.content[bi, best_step[bi, li] % self.depth, self.src[li]]
            self.held_step[bi, li] = best_step[bi, li]


# -------------------------------------------------------------------- network
class Network:
    """Batched, seeded communication model producing an :class:`Inbox` per control step.

    Parameters
    ----------
    graph : CommGraph
        The nominal (base) extended communication graph, active from ``t = 0``
        until the first scheduled switch.
    faults : LinkFaults, optional
        Link faults (default: none).
    topology : TopologySchedule, optional
        Switching topology (default: static ``graph``).
    dt : float
        Control step [s], > 0; ages are ``steps * dt``.
    n_slots : int, optional
        Slots per receiver ``K`` (default: the union graph's largest follower
        in-degree; must be at least that).
    batch_shape : int or tuple of int, optional
        Leading shape of the worlds, default ``(1,)``.

    Attributes
    ----------
    slots : SlotTable
        Fixed slot layout over the union of all edges that can ever exist;
        ``slots.source[i, k]`` is the sender in slot ``k`` of receiver ``i``.
        (Its ``weight`` is that of the union graph, not the current weights.)

    See the module docstring for the exact semantics.
    """

    def __init__(
        self,
        graph: CommGraph,
        *,
        faults: LinkFaults | None = None,
        topology: TopologySchedule | None = None,
        dt: float,
        n_slots: int | None = None,
        batch_shape: int | tuple[int, ...] = (1,),
    ) -> None:
        if not isinstance(graph, CommGraph):
            raise TypeError(f"graph: expected a CommGraph, got {type(graph).__name__}")
        faults = LinkFaults() if faults is None else faults
        if not isinstance(faults, LinkFaults):
            raise TypeError(f"faults: expected a LinkFaults or None, got {type(faults).__name__}")
        topology = TopologySchedule() if topology is None else topology
        if not isinstance(topology, TopologySchedule):
            raise TypeError(
                f"topology: expected a TopologySchedule or None, got {type(topology).__name__}"
            )
        if isinstance(dt, bool) or not isinstance(dt, (int, float, np.integer, np.floating)):
            raise TypeError(f"dt: must be a number of seconds > 0, got {dt!r}")
        if not (math.isfinite(float(dt)) and float(dt) > 0.0):
            raise ValueError(f"dt: must be finite and > 0 s, got {dt!r}")
        self.dt = float(dt)
        self.graph = graph
        self.faults = faults
        self.topology = topology
        self.batch_shape = _batch_shape(batch_shape)
        n = graph.n_vehicles
        self.n_vehicles = n

        adjs = [graph.adjacency] + [a for _, a in topology.switches]
        for idx, a in enumerate(adjs[1:]):
            if a.shape != graph.adjacency.shape:
                raise ValueError(
                    f"topology.switches[{idx}]: graph has shape {a.shape}, expected "
                    f"{graph.adjacency.shape} for the {n} vehicles of graph"
                )
        union = CommGraph(np.max(np.stack(adjs), axis=0))  # superset of graph: reachable
        if n_slots is not None:
            n_slots = _int_param(n_slots, "n_slots", 0)
        self.slots = SlotTable.from_graph(union, n_slots)
        src = self.slots.source
        self._exists = src >= 0  # (N, K)
        self._src0 = np.where(self._exists, src, 0)
        self._switch_times = np.array([t for t, _ in topology.switches], dtype=float)
        # each link's own fixed delay in slot layout (N*K,) and for the leader links (N,)
        self._fol_link_delay = self._lead_link_delay = None
        if faults.link_delay_steps is not None:
            table = np.array(faults.link_delay_steps, dtype=np.int64)
            if table.shape != graph.adjacency.shape:
                raise ValueError(
                    f"faults.link_delay_steps: has shape {table.shape}, expected "
                    f"{graph.adjacency.shape} (N+1 = {n + 1} nodes, node 0 = v0)"
                )
            rows = np.arange(1, n + 1)[:, None]
            self._fol_link_delay = np.where(self._exists, table[rows, self._src0 + 1], 0).ravel()
            self._lead_link_delay = table[1:, 0].copy()
        # raw A* entries in slot layout per graph (index 0: the base graph)
        rows = np.arange(1, n + 1)[:, None]
        stack = np.stack(adjs)  # (G, N+1, N+1)
        self._raw_slot = np.where(self._exists, stack[:, rows, self._src0 + 1], 0.0)  # (G, N, K)
        self._raw_lead = stack[:, 1:, 0].copy()  # (G, N)
        # row sums exactly as CommGraph.normalized_adjacency computes them
        self._rowsum = np.stack([a.sum(axis=1)[1:] for a in adjs])  # (G, N)
        self._static = not topology.switches and not topology.is_markov
        self._ideal = (
            self._static
            and faults.max_delay_steps == 0
            and not faults.lossy
            and faults.message_period_steps == 1
        )
        self._static_inputs = (self._raw_slot[0] > 0).sum(axis=-1) + (self._raw_lead[0] > 0)
        period = faults.message_period_steps
        self._phase = (np.arange(n) % period) if faults.staggered_phases else np.zeros(n, int)
        self._track_last = (
            faults.isolation == "hold"
            and (not self._static or math.isfinite(faults.max_age) or not faults.initial_handshake)
        )
        self._rng: Streams | None = None
        self._fol: _Channel | None = None
        self._n_fields: int | None = None
        self._alloc_state()

    #: The network's own per-world state arrays (besides its channels and holds).
    _STATE = ("_step", "_markov_up", "_markov_lead_up", "_ge_bad", "_gidx", "_link_up",
              "_lead_up", "_isolated", "_n_inputs")

    # ------------------------------------------------------------ bookkeeping
    @property
    def n_slots(self) -> int:
        return self.slots.n_slots

    def _alloc_state(self) -> None:
        b, n, k = self._b, self.n_vehicles, self.n_slots
        self._step = np.zeros(b, dtype=np.int64)
        self._markov_up = np.ones((b, n, k), dtype=bool)
        self._markov_lead_up = np.ones((b, n), dtype=bool)
        ge_shape = (b, n * k + n)  # follower links then leader links
        self._ge_bad = np.zeros(ge_shape, dtype=bool)
        self._gidx = np.zeros(b, dtype=np.int64)
        self._link_up = np.broadcast_to(self._raw_slot[0] > 0, (b, n, k)).copy()
        self._lead_up = np.broadcast_to(self._raw_lead[0] > 0, (b, n)).copy()
        self._isolated = np.zeros((b, n), dtype=bool)
        self._n_inputs = np.zeros((b, n), dtype=np.int64)
        # (link_up, lead_up, disconnected) of the last reachability search
        self._reach: tuple[np.ndarray, np.ndarray, np.ndarray] | None = None
        self._last: dict[str, np.ndarray] | None = None
        self._lead = _Channel(
            b, self._lead_depth, np.zeros(n, dtype=np.int64), 1, 2
        )

    @property
    def _b(self) -> int:
        return int(np.prod(self.batch_shape))

    @property
    def _lead_depth(self) -> int:
        return self.faults.max_delay_steps + 1 if self.faults.leader_faults else 1

    def _alloc_followers(self, n_fields: int) -> None:
        self._n_fields = n_fields
        b, n, k = self._b, self.n_vehicles, self.n_slots
        self._fol = _Channel(
            b, self.faults.max_delay_steps + 1, self._src0.ravel(), n, n_fields
        )
        if self._track_last:
            self._last = {
                "has": np.zeros((b, n), dtype=bool),
                "weight": np.zeros((b, n, k)),
                "valid": np.zeros((b, n, k), dtype=bool),
                "sent": np.zeros((b, n, k), dtype=np.int64),
                "data": np.zeros((b, n, k, n_fields)),
                "leader_weight": np.zeros((b, n)),
                "leader": np.zeros((b, n, 2)),
            }

    # ------------------------------------------------------------------ reset
    def reset(self, rng: np.random.Generator | Streams, mask: ArrayLike | None = None) -> None:
        """Clear buffers and fault states (of the worlds where ``mask``) and store ``rng``.

        Parameters
        ----------
        rng : numpy.random.Generator or Streams
            The one random stream (or one per world,
            :class:`~auv_coord_env.streams.WorldStreams`); all later draws of
            :meth:`deliver` use it.
        mask : array_like of bool, optional
            Shape ``batch_shape``; worlds to reset (default: all).  The others
            keep their buffers and step counters.
        """
        if not is_streams(rng):
            raise TypeError(
                f"rng: must be a numpy.random.Generator (np.random.default_rng(seed)), "
                f"got {type(rng).__name__}"
            )
        streams = as_streams(rng, self._b)
        if mask is None:
            m = np.ones(self._b, dtype=bool)
        else:
            mk = np.asarray(mask)
            if mk.dtype != bool or mk.shape != self.batch_shape:
                raise ValueError(
                    f"mask: must be a bool array of shape batch_shape={self.batch_shape}, "
                    f"got dtype {mk.dtype} and shape {mk.shape}"
                )
            m = mk.reshape(-1)
        self._rng = streams
        self._step[m] = 0
        self._markov_up[m] = True
        self._markov_lead_up[m] = True
        self._isolated[m] = False
        self._n_inputs[m] = 0
        ge = self.faults.gilbert_elliott
        if ge is not None:
            self._ge_bad[m] = streams.random_where(m, self._ge_bad.shape) < ge.stationary_bad
        self._lead.clear(m)
        if self._fol is not None:
            self._fol.clear(m)
        if self._last is not None:
            for arr in self._last.values():
                arr[m] = 0

    # ---------------------------------------------------------------- deliver
    def deliver(
        self,
        t: ArrayLike,
        depth: np.ndarray,
        depth_rate: np.ndarray,
        pitch: np.ndarray,
        pitch_rate: np.ndarray,
        message: np.ndarray,
        desired_depth: ArrayLike,
        desired_depth_rate: ArrayLike,
        *,
        mask: ArrayLike | None = None,
    ) -> Inbox:
        """One control step: transmit this step's packets and return what each vehicle holds.

        Parameters
        ----------
        t : float or array_like
            Time [s], scalar or shape ``batch_shape`` (used by a topology schedule).
        depth, depth_rate, pitch, pitch_rate : numpy.ndarray
            Each vehicle's packet fields, shape ``batch_shape + (N,)`` [m, m/s, rad, rad/s].
        message : numpy.ndarray
            Shape ``batch_shape + (N, M)``.
        desired_depth, desired_depth_rate : float or array_like
            The leader's ``z_d`` [m] and ``z_d_dot`` [m/s], scalar or ``batch_shape``.

        mask : array_like of bool, optional
            Shape ``batch_shape``: only these worlds take this step (a masked reset's
            first delivery: the other worlds have had this step's delivery already);
            the others keep every fault state, buffer and counter.  The random draws
            have the shapes of a full delivery either way, so the stream stays seeded.

        Returns
        -------
        Inbox
            Shapes ``batch_shape + (N,)`` / ``(N, K)`` / ``(N, K, M)``; the worlds not
            in ``mask`` get what they would have got, but their state does not advance.
        """
        if self._rng is None:
            raise RuntimeError("call reset(rng) before deliver()")
        if mask is None:
            return self._deliver(t, depth, depth_rate, pitch, pitch_rate, message,
                                 desired_depth, desired_depth_rate)
        mk = np.asarray(mask)
        if mk.dtype != bool or mk.shape != self.batch_shape:
            raise ValueError(f"mask: must be a bool array of shape batch_shape="
                             f"{self.batch_shape}, got dtype {mk.dtype} and shape {mk.shape}")
        keep = ~mk.reshape(-1)
        saved = [(holder, name, _get(holder, name)[keep].copy())
                 for holder, name in self._world_state()]
        inbox = self._deliver(t, depth, depth_rate, pitch, pitch_rate, message, desired_depth,
                              desired_depth_rate)
        for holder, name, old in saved:
            _get(holder, name)[keep] = old
        return inbox

    def _world_state(self) -> list[tuple[Any, str]]:
        """Every per-world state array (leading axis B) as (holder, name) pairs."""
        items: list[tuple[Any, str]] = [(self, name) for name in self._STATE]
        for channel in (self._lead, self._fol):
            if channel is not None:
                items += [(channel, name) for name in _Channel.STATE]
        if self._last is not None:
            items += [(self._last, key) for key in self._last]
        return items

    def _deliver(self, t: ArrayLike, depth: np.ndarray, depth_rate: np.ndarray,
                 pitch: np.ndarray, pitch_rate: np.ndarray, message: np.ndarray,
                 desired_depth: ArrayLike, desired_depth_rate: ArrayLike) -> Inbox:
        """:meth:`deliver` of every world."""
        bs, b, n, k = self.batch_shape, self._b, self.n_vehicles, self.n_slots
        fields = []
        for name, arr in (
            ("depth", depth), ("depth_rate", depth_rate), ("pitch", pitch),
            ("pitch_rate", pitch_rate),
        ):
            a = np.asarray(arr, dtype=float)
            if a.shape != bs + (n,):
                raise ValueError(f"{name}: expected shape {bs + (n,)}, got {a.shape}")
            fields.append(a.reshape(b, n, 1))
        msg = np.asarray(message, dtype=float)
        if msg.ndim != len(bs) + 2 or msg.shape[:-1] != bs + (n,):
            raise ValueError(f"message: expected shape {bs + (n,)} + (M,), got {msg.shape}")
        m_dim = msg.shape[-1]
        if self._fol is None:
            self._alloc_followers(4 + m_dim)
        elif self._n_fields != 4 + m_dim:
            raise ValueError(
                f"message: M={m_dim} differs from M={(self._n_fields or 4) - 4} of the first "
                f"deliver() call; build a new Network for another message size"
            )
        if self._ideal:
            # No faults and a static topology: the ideal delivery.  The general
            # path below gives the same arrays bit for bit (tested); this is faster.
            self._step += 1
            self._lead.held_step[:] = (self._step - 1)[:, None]
            self._n_inputs = np.broadcast_to(self._static_inputs, (b, n)).copy()
            dd = _per_world(desired_depth, bs, "desired_depth").reshape(bs)
            dr = _per_world(desired_depth_rate, bs, "desired_depth_rate").reshape(bs)
            z, z_rate, pitch_, q = (x.reshape(bs + (n,)) for x in fields)
            return self.slots.deliver(z, z_rate, pitch_, q, msg, dd, dr)
        fol, rng, n_fields = self._fol, self._rng, self._n_fields
        assert fol is not None and rng is not None and n_fields is not None  # set by reset/alloc
        packet = np.concatenate(fields + [msg.reshape(b, n, m_dim)], axis=-1)
        lead_packet = np.stack(
            [_per_world(desired_depth, bs, "desired_depth"),
             _per_world(desired_depth_rate, bs, "desired_depth_rate")],
            axis=-1,
        )[:, None, :]  # (B, 1, 2)

        f, step = self.faults, self._step
        first = step == 0
        handshake = first if f.initial_handshake else np.zeros(b, dtype=bool)

        # 1. topology
        self._advance_topology(t, rng, first)
        link_up, lead_up = self._link_up, self._lead_up
        if not self._static:
            fol.cut(~link_up.reshape(b, n * k))
            self._lead.cut(~lead_up)

        # 2.-4. transmission, loss, delay (draw order: follower links, leader links)
        lossy_state = self._ge_advance(rng)
        transmit = (step[:, None] % f.message_period_steps) == self._phase  # (B, N)
        sent = link_up & transmit[:, self._src0]
        arrival = self._arrivals(rng, sent.reshape(b, n * k), handshake, lossy_state, 0,
                                 leader=False)
        fol.push_and_collect(step, packet, arrival)
        if f.leader_faults:
            lead_sent = lead_up & (step % f.message_period_steps == 0)[:, None]
            lead_arr = self._arrivals(rng, lead_sent, handshake, lossy_state, n * k,
                                      leader=True)
        else:
            lead_arr = np.where(lead_up, step[:, None], _NEVER)
        self._lead.push_and_collect(step, lead_packet, lead_arr)

        # 5. hold and max_age
        held_step = fol.held_step.reshape(b, n, k)
        age_steps = step[:, None, None] - held_step
        usable = link_up & (held_step >= 0)
        lead_held = self._lead.held_step
        lead_ok = lead_up & (lead_held >= 0)
        if math.isfinite(f.max_age):
            usable &= age_steps * self.dt <= f.max_age
            lead_ok &= (step[:, None] - lead_held) * self.dt <= f.max_age

        # 6. weights over the usable links of the current graph
        g = self._gidx
        raw_s = self._raw_slot[g]  # (B, N, K)
        raw_l = self._raw_lead[g]  # (B, N)
        num_s = np.where(usable, raw_s, 0.0)
        num_l = np.where(lead_ok, raw_l, 0.0)
        n_in = usable.sum(axis=-1) + lead_ok
        complete = np.all(usable | (raw_s == 0.0), axis=-1) & (lead_ok | (raw_l == 0.0))
        denom = np.where(complete, self._rowsum[g], num_s.sum(axis=-1) + num_l)
        denom = np.where(n_in > 0, denom, 1.0)
        weight = num_s / denom[..., None]
        lead_w = num_l / denom
        data = np.where(usable[..., None], fol.held.reshape(b, n, k, n_fields), 0.0)
        lead_data = np.where((lead_w > 0)[..., None], self._lead.held, 0.0)
        sent_step = np.where(usable, held_step, step[:, None, None])
        valid = usable

        # 7. isolation
        isolated = n_in == 0
        self._isolated = isolated
        self._n_inputs = n_in
        last = self._last
        if last is not None:
            ok = ~isolated
            ok3, ok4 = ok[..., None], ok[..., None, None]
            last["has"] |= ok
            np.copyto(last["weight"], weight, where=ok3)
            np.copyto(last["valid"], valid, where=ok3)
            np.copyto(last["sent"], sent_step, where=ok3)
            np.copyto(last["data"], data, where=ok4)
            np.copyto(last["leader_weight"], lead_w, where=ok)
            np.copyto(last["leader"], lead_data, where=ok3)
            hold = isolated & last["has"]
            if hold.any():
                h3, h4 = hold[..., None], hold[..., None, None]
                weight = np.where(h3, last["weight"], weight)
                valid = np.where(h3, last["valid"], valid)
                sent_step = np.where(h3, last["sent"], sent_step)
                data = np.where(h4, last["data"], data)
                lead_w = np.where(hold, last["leader_weight"], lead_w)
                lead_data = np.where(h3, last["leader"], lead_data)
                # depth hold: a frozen reference must not keep its feed-forward
                # rate (z_ref fixed with z_ref_dot != 0 drifts, without bound
                # once |z_ref_dot| > lambda_z * phi_z)
                data[..., _DEPTH_RATE] = np.where(hold[..., None], 0.0, data[..., _DEPTH_RATE])
                lead_data[..., 1] = np.where(hold, 0.0, lead_data[..., 1])
        age = np.where(valid, (step[:, None, None] - sent_step) * self.dt, 0.0)
        self._step = step + 1

        shp = bs + (n,)
        return Inbox(
            leader_weight=lead_w.reshape(shp),
            leader_depth=lead_data[..., 0].reshape(shp),
            leader_depth_rate=lead_data[..., 1].reshape(shp),
            weight=weight.reshape(shp + (k,)),
            valid=valid.reshape(shp + (k,)),
            age=age.reshape(shp + (k,)),
            depth=data[..., 0].reshape(shp + (k,)),
            depth_rate=data[..., 1].reshape(shp + (k,)),
            pitch=data[..., 2].reshape(shp + (k,)),
            pitch_rate=data[..., 3].reshape(shp + (k,)),
            message=data[..., 4:].reshape(shp + (k, m_dim)),
        )

    # ------------------------------------------------------------ internals
    def _advance_topology(self, t: ArrayLike, rng: Streams, first: np.ndarray) -> None:
        if self._static:
            return
        topo = self.topology
        if topo.switches:
            tt = _per_world(t, self.batch_shape, "t")
            self._gidx = np.searchsorted(
                self._switch_times, tt + _SWITCH_SLACK * self.dt, side="right"
            )
        in_graph = self._raw_slot[self._gidx] > 0.0
        lead_in = self._raw_lead[self._gidx] > 0.0
        if topo.is_markov:
            self._markov_up = _markov_step(rng, self._markov_up, topo, first[:, None, None])
            if topo.include_leader:
                self._markov_lead_up = _markov_step(
                    rng, self._markov_lead_up, topo, first[:, None]
                )
            in_graph &= self._markov_up
            lead_in &= self._markov_lead_up
        self._link_up = in_graph
        self._lead_up = lead_in

    def _ge_advance(self, rng: Streams) -> np.ndarray | None:
        """Advance every link's Gilbert-Elliott state; return each link's loss probability."""
        f = self.faults
        ge = f.gilbert_elliott
        if ge is None:
            return None
        u = rng.random(self._ge_bad.shape)
        bad = self._ge_bad
        self._ge_bad = np.where(bad, u >= ge.p_bad_to_good, u < ge.p_good_to_bad)
        return np.where(self._ge_bad, ge.loss_in_bad, ge.loss_in_good)

    def _arrivals(
        self,
        rng: Streams,
        sent: np.ndarray,
        handshake: np.ndarray,
        ge_loss: np.ndarray | None,
        offset: int,
        *,
        leader: bool,
    ) -> np.ndarray:
        """Arrival step per link (B, L) for packets ``sent`` this step; draws jitter and loss.

        ``offset`` is where these links start in the Gilbert-Elliott state (the leader
        links follow the N*K follower links); ``leader`` says which set they are.  Not
        ``offset == 0``: with K = 0 (nobody hears another vehicle) the leader links
        start at 0 too.
        """
        f, step = self.faults, self._step
        delay = np.full(sent.shape, f.delay_steps, dtype=np.int64)
        per_link = self._lead_link_delay if leader else self._fol_link_delay
        if per_link is not None:
            delay += per_link
        if f.delay_jitter_steps:
            delay += rng.integers(0, f.delay_jitter_steps + 1, sent.shape)
        if f.lossy:
            p = np.full(sent.shape, f.loss_probability)
            if ge_loss is not None:
                q = ge_loss[:, offset:offset + sent.shape[1]]
                p = 1.0 - (1.0 - p) * (1.0 - q)
            sent = sent & ~(rng.random(sent.shape) < p)
        hs = handshake[:, None]
        if hs.any():
            up = self._lead_up if leader else self._link_up.reshape(sent.shape)
            sent = np.where(hs, up, sent)
            delay = np.where(hs, 0, delay)
        return np.where(sent, step[:, None] + delay, _NEVER)

    # ------------------------------------------------------------- reporting
    @property
    def adjacency(self) -> np.ndarray:
        """Current working ``A*`` per world, shape ``batch_shape + (N+1, N+1)`` (row = receiver).

        Entries of the links that are up now (topology only: loss, delay and
        the message rate do not remove a link).
        """
        b, n = self._b, self.n_vehicles
        adj = np.zeros((b, n + 1, n + 1))
        raw = np.where(self._link_up, self._raw_slot[self._gidx], 0.0)
        ii, kk = np.nonzero(self._exists)
        adj[:, ii + 1, self._src0[ii, kk] + 1] = raw[:, ii, kk]
        adj[:, 1:, 0] = np.where(self._lead_up, self._raw_lead[self._gidx], 0.0)
        return adj.reshape(self.batch_shape + (n + 1, n + 1))

    @property
    def disconnected(self) -> np.ndarray:
        """``disconnected``: True where a vehicle has no directed path from v0 over working links.

        Shape ``batch_shape + (N,)``.
        """
        up, lead_up = self._link_up, self._lead_up
        last = self._reach
        # the links change at a switch or a Markov flip only: search again only then
        # (the core reads this every step; the search was 5 % of a faulty benchmark)
        if (last is None or not np.array_equal(last[0], up)
                or not np.array_equal(last[1], lead_up)):
            reach = lead_up.copy()
            for _ in range(self.n_vehicles):
                new = lead_up | np.any(up & reach[:, self._src0], axis=-1)
                if np.array_equal(new, reach):
                    break
                reach = new
            last = self._reach = (up.copy(), lead_up.copy(), ~reach)
        return last[2].reshape(self.batch_shape + (self.n_vehicles,)).copy()

    @property
    def isolated(self) -> np.ndarray:
        """Where a vehicle had no usable input at the last :meth:`deliver` (the isolation
        policy applied), shape ``batch_shape + (N,)``; ``status()["isolated"]``."""
        return self._isolated.reshape(self.batch_shape + (self.n_vehicles,)).copy()

    def status(self) -> dict[str, np.ndarray]:
        """Connectivity and fault state after the last :meth:`deliver`, for ``infos``.

        Returns
        -------
        dict
            ``disconnected`` (bool, ``batch_shape + (N,)``): no path from v0 over
            working links; ``isolated`` (bool, ``(N,)``): no usable input this step
            (the isolation policy applied); ``n_inputs`` (int, ``(N,)``): usable
            inputs incl. the leader; ``link_up`` (bool, ``(N, K)``) and
            ``leader_link_up`` (bool, ``(N,)``): topology state per link;
            ``leader_age`` (float [s], ``(N,)``): age of the held leader packet
            (0 where none); ``adjacency`` (``(N+1, N+1)``): current working ``A*``;
            ``graph_index`` (int, ``batch_shape``): active schedule entry (0: the
            base graph); ``step`` (int, ``batch_shape``): steps delivered since reset.
        """
        bs, n = self.batch_shape, self.n_vehicles
        held = self._lead.held_step
        last = self._step[:, None] - 1
        leader_age = np.where(held >= 0, (last - held) * self.dt, 0.0)
        return {
            "disconnected": self.disconnected,
            "isolated": self.isolated,
            "n_inputs": self._n_inputs.reshape(bs + (n,)).copy(),
            "link_up": self._link_up.reshape(bs + (n, self.n_slots)).copy(),
            "leader_link_up": self._lead_up.reshape(bs + (n,)).copy(),
            "leader_age": leader_age.reshape(bs + (n,)),
            "adjacency": self.adjacency,
            "graph_index": self._gidx.reshape(bs).copy(),
            "step": self._step.reshape(bs).copy(),
        }


def _get(holder: Any, name: str) -> np.ndarray:
    return holder[name] if isinstance(holder, dict) else getattr(holder, name)


def _markov_step(
    rng: Streams, up: np.ndarray, topo: TopologySchedule, first: np.ndarray
) -> np.ndarray:
    """One step of the per-edge failure/recovery chain; all up where ``first``."""
    u = rng.random(up.shape)
    new = np.where(up, u >= topo.p_fail, u < topo.p_recover)
    return np.where(first, True, new)


def _per_world(value: ArrayLike, batch_shape: tuple[int, ...], name: str) -> np.ndarray:
    a = np.asarray(value, dtype=float)
    try:
        return np.broadcast_to(a, batch_shape).reshape(-1)
    except ValueError:
        raise ValueError(
            f"{name}: must be a scalar or broadcastable to batch_shape={batch_shape}, "
            f"got shape {a.shape}"
        ) from None


def _batch_shape(value: object) -> tuple[int, ...]:
    if isinstance(value, (int, np.integer)) and not isinstance(value, bool):
        value = (int(value),)
    try:
        shape = tuple(_int_param(v, "batch_shape", 1) for v in value)  # type: ignore[attr-defined]
    except TypeError:
        raise TypeError(
            f"batch_shape: must be an int or a tuple of ints >= 1, got {value!r}"
        ) from None
    if not shape:
        raise ValueError("batch_shape: must have at least one dimension, got ()")
    return shape
