"""Scripted baselines as policies of the observation: the paper's SMC and adaptive SMC.

A policy maps each agent's observation (``auv_coord_env.envs.core.ObservationLayout``)
to its action ``[rudder / rudder_limit, message...]`` and keeps one controller state
per agent.  It uses nothing but

* the agent's observation, decoded with the layout's ``own_measurements`` / ``inbox``;
* what a real vehicle's autopilot is built with: its nominal model (a
  :class:`~auv_coord_env.dynamics.vehicle.PitchModel` or a
  :class:`~auv_coord_env.dynamics.vehicle.Vehicle`), its gains, its control step, its
  rudder limit and the observation layout (``n_slots``, ``message_dim``).

It never reads the environment's state.  Three ways to call it:

* ``act(observations)``: the PettingZoo parallel API, ``{agent: obs} -> {agent: action}``
  (any subset of agents; each agent has its own controller, created at its first
  observation or :meth:`reset`);
* ``act_one(agent, observation)``: one agent (the AEC API, or a Gymnasium
  single-vehicle env);
* ``policy(obs)`` with ``obs`` of shape ``(B, N, obs_dim)`` (any leading batch shape):
  one batched controller whose element ``(b, i)`` only ever reads ``obs[b, i]``
  (for vector envs and benchmarks; its state is separate from the per-agent ones).

The action is ``clip(delta_cmd / rudder_limit, -1, 1)`` followed by the controller's
message (:func:`auv_coord_env.control.smc.encode_message`: its pitch reference and
rate) in the first two message floats, zeros in any further ones.
"""

from __future__ import annotations

import dataclasses
import math
import warnings
from collections.abc import Mapping, Sequence
from typing import Any, ClassVar

import numpy as np

from auv_coord_env.comms import Inbox
from auv_coord_env.control.smc import (
    MESSAGE_DIM,
    AdaptationGains,
    AdaptiveSlidingModeController,
    ControlTerms,
    DepthLoopGains,
    GroupedSlidingModeController,
    SlidingModeController,
    SMCGains,
    paper_adaptation_signal,
)
from auv_coord_env.dynamics.vehicle import PAPER_AUV, PitchModel, Vehicle
from auv_coord_env.envs.task import ObservationLayout

__all__ = ["TUNED_VEHICLES", "ASMCPolicy", "EnvelopeWarning", "GroupedSMCPolicy", "SMCPolicy",
           "ScriptedPolicy", "env_knowledge"]

# Default gains (frozen, so one shared instance is safe): the paper's.
_DEPTH = DepthLoopGains()
_SMC = SMCGains()
_ADAPTATION = AdaptationGains()


class EnvelopeWarning(UserWarning):
    """A scripted policy runs its default gains outside the setups they were checked on.

    The defaults (the paper's SMC/ASMC gains, the PID tuned by
    :func:`baselines.pid.tune_pid`) were chosen and checked on the paper's Table 1 vehicle
    (:data:`TUNED_VEHICLES`); ``docs/baselines.md`` ("Where the default gains hold")
    lists what was measured elsewhere.  Raised (as a warning) by the constructor when
    the autopilot's model is another vehicle and the gains are the defaults, and by
    :meth:`ScriptedPolicy.from_env` when the sign-switching SMC/ASMC (no boundary layer)
    runs on a graph with a directed cycle among the vehicles.  Pass gains explicitly
    (or use the ``-bl`` variant) to say you chose them.
    """


#: The vehicles whose pitch model the default gains were tuned and checked on.
TUNED_VEHICLES: tuple[Vehicle, ...] = (PAPER_AUV,)


def _is_tuned_model(model: PitchModel) -> bool:
    return any(np.allclose(model.a, v.pitch_model().a, rtol=1e-9, atol=0.0)
               and math.isclose(model.b, v.pitch_model().b, rel_tol=1e-9)
               for v in TUNED_VEHICLES)


def _pitch_model(model: object) -> PitchModel:
    if isinstance(model, Vehicle):
        return model.pitch_model()
    if isinstance(model, PitchModel):
        return model
    raise TypeError(f"model: expected a PitchModel or a Vehicle, got {type(model).__name__}")


def _check_type(name: str, value: object, cls: type) -> None:
    if not isinstance(value, cls):
        raise TypeError(f"{name}: expected a {cls.__name__}, got {type(value).__name__}")


def env_knowledge(env: Any) -> dict[str, Any]:
    """What :meth:`ScriptedPolicy.from_env` reads from an env, as constructor arguments.

    Reads only ``env.unwrapped`` (``env`` itself if it has none) and on it:

    * ``layout``: the public :class:`ObservationLayout` of every shell (parallel, AEC
      via ``unwrapped``, Gymnasium single/fleet, vector env);
    * ``config.control_dt``: the control step [s];
    * ``config.vehicles``: their common ``rudder_limit`` [rad], and their common
      ``pitch_model()`` as the default nominal model.

    Returns ``{"layout", "dt", "rudder_limit", "model"}``; ``model`` is None for a
    heterogeneous fleet (then pass ``model=`` yourself).  A fleet whose vehicles have
    different rudder limits raises ``ValueError``.
    """
    base = getattr(env, "unwrapped", env)
    try:
        layout, cfg = base.layout, base.config
    except AttributeError:
        raise TypeError(
            f"env: expected an auv_coord_env environment (with .layout and .config), "
            f"got {type(env).__name__}"
        ) from None
    vehicles = tuple(cfg.vehicles)
    limits = {v.rudder_limit for v in vehicles}
    if len(limits) != 1:
        raise ValueError(
            f"env: the vehicles have different rudder limits {sorted(limits)}; build the "
            "policy with an explicit rudder_limit"
        )
    models = {v.pitch_model() for v in vehicles}
    return {
        "layout": layout,
        "dt": float(cfg.control_dt),
        "rudder_limit": float(limits.pop()),
        "model": models.pop() if len(models) == 1 else None,
    }


class ScriptedPolicy:
    """Common machinery of the scripted policies (see the module docstring).

    Parameters
    ----------
    model
        The autopilot's nominal model: a :class:`PitchModel` or a :class:`Vehicle`
        (its ``pitch_model()`` at the cruise speed).  The plant may differ.
    layout
        The observation layout (``n_slots``, ``message_dim``).
    dt
        Control step [s].
    rudder_limit
        Stern-plane limit [rad]; the rudder action is ``clip(delta / rudder_limit, -1, 1)``.
    """

    #: Whether the controller reads its neighbours' messages (then message_dim >= 2 is
    #: needed wherever the graph gives an agent neighbours).
    reads_messages: ClassVar[bool] = True

    def __init__(
        self, *, model: PitchModel | Vehicle, layout: ObservationLayout, dt: float,
        rudder_limit: float,
    ) -> None:
        self.model = _pitch_model(model)
        _check_type("layout", layout, ObservationLayout)
        limits = (("dt", dt, math.inf), ("rudder_limit", rudder_limit, math.pi / 2))
        for name, value, high in limits:
            if isinstance(value, bool) or not isinstance(value, (int, float, np.floating)) \
                    or not (math.isfinite(value) and 0 < value <= high):
                raise ValueError(f"{name}: must be a finite number in (0, {high:g}], got {value!r}")
        if self.reads_messages and layout.n_slots > 0 and layout.message_dim < MESSAGE_DIM:
            raise ValueError(
                f"layout: {type(self).__name__} reads each neighbour's pitch reference from its "
                f"message ({MESSAGE_DIM} floats), but message_dim = {layout.message_dim} with "
                f"{layout.n_slots} neighbour slot(s); use message_dim >= {MESSAGE_DIM} (the "
                "PettingZoo env's default) or a graph without follower links"
            )
        self.layout = layout
        self.dt = float(dt)
        self.rudder_limit = float(rudder_limit)
        self.action_dim = 1 + layout.message_dim
        self._agents: dict[str, Any] = {}
        self._batch: Any = None
        #: The last :class:`ControlTerms` of each agent (shape (1, 1) arrays), for logging.
        self.last_terms: dict[str, ControlTerms] = {}
        #: The last :class:`ControlTerms` of the batched call (shape (B, N) arrays).
        self.last_batch_terms: ControlTerms | None = None

    # ------------------------------------------------------------- building
    @classmethod
    def from_env(cls, env: Any, *, model: PitchModel | Vehicle | None = None,
                 **gains: Any) -> ScriptedPolicy:
        """A policy for ``env`` (what it reads: :func:`env_knowledge`).

        ``model`` defaults to the env's own vehicle, i.e. an autopilot that knows the
        simulated plant exactly; pass the nominal model for a model-mismatch study.
        ``gains`` are the class's gain keywords (unknown ones raise ``TypeError``).
        """
        known = env_knowledge(env)
        default = known.pop("model")
        if model is None:
            if default is None:
                raise ValueError(
                    "model: the env's vehicles differ (heterogeneous fleet); pass the "
                    "autopilot's nominal model explicitly, model=..."
                )
            model = default
        policy = cls(model=model, **known, **gains)
        policy._warn_graph(getattr(getattr(env, "unwrapped", env), "config", None))
        return policy

    def _new_controller(self) -> Any:
        raise NotImplementedError

    # -------------------------------------------------------------- envelope
    def uses_default_gains(self) -> bool:
        """True when every gain is the class default (a boundary layer of the ``-bl``
        variants counts as default: it is derived from ``dt``)."""
        raise NotImplementedError

    def _warn_outside_envelope(self) -> None:
        """:class:`EnvelopeWarning` for default gains on a model they were not tuned on."""
        if self.uses_default_gains() and not _is_tuned_model(self.model):
            warnings.warn(
                f"{type(self).__name__}: the default gains were tuned and checked on the "
                f"paper's Table 1 vehicle only; this autopilot's model is another vehicle "
                f"(b = {self.model.b:.4g}, a1 = {self.model.a1:.4g}), on which they may leave "
                "the envelope (docs/baselines.md, 'Where the default gains hold': the PID "
                "reaches max_pitch in 2.25 s on REMUS 100).  Pass the gains explicitly to "
                "silence this.", EnvelopeWarning, stacklevel=3)

    def _warn_graph(self, config: Any) -> None:
        """Hook of :meth:`from_env`: warnings that need the env's graph."""

    # ---------------------------------------------------------------- state
    def reset(self, agents: Sequence[str] | None = None) -> None:
        """Restore the initial controller state of ``agents`` (all, and the batch, if None)."""
        if agents is None:
            self._agents.clear()
            self.last_terms.clear()
            self._batch = None
            self.last_batch_terms = None
            return
        if isinstance(agents, str) or not isinstance(agents, Sequence):
            raise TypeError(f"agents: expected a sequence of agent names, got {agents!r}")
        for agent in agents:
            self._agents.pop(agent, None)
            self.last_terms.pop(agent, None)

    def reset_worlds(self, mask: np.ndarray) -> None:
        """Batched call only: restore the initial state of the worlds where ``mask`` (B,) holds.

        For vector envs with autoreset.  (It replaces rows of the batched controller's
        ``state`` by those of a freshly reset controller.)
        """
        if self._batch is None:
            return
        ctrl, shape = self._batch
        m = np.asarray(mask, dtype=bool)
        if m.shape != shape[:1]:
            raise ValueError(f"mask: expected shape {shape[:1]}, got {m.shape}")
        fresh = self._new_controller()
        fresh.reset(shape)
        _replace_rows(ctrl.state, fresh.state, m)

    def controller(self, agent: str) -> Any:
        """The controller of ``agent`` (e.g. to log the adaptive estimates)."""
        return self._agents[agent]

    @property
    def batch_controller(self) -> Any:
        """The batched controller of the running episode (None before the first batched
        call after :meth:`reset`), e.g. to read its reference filter's state."""
        return None if self._batch is None else self._batch[0]

    # ------------------------------------------------------------------ acting
    def act(self, observations: Mapping[str, np.ndarray]) -> dict[str, np.ndarray]:
        """``{agent: observation}`` -> ``{agent: action}`` (PettingZoo parallel API)."""
        return {agent: self.act_one(agent, obs) for agent, obs in observations.items()}

    def act_one(self, agent: str, observation: np.ndarray) -> np.ndarray:
        """The action of ``agent`` (shape (1 + M,)) from its observation (shape (obs_dim,)).

        Computed in float64; returned in the observation's float dtype (float32 for the
        v1 envs' float32 spaces, so that ``action_space.contains`` holds).
        """
        given = np.asarray(observation)
        out_dtype = given.dtype if given.dtype.kind == "f" else np.dtype(np.float64)
        obs = given.astype(float)
        if obs.shape != (self.layout.obs_dim,):
            raise ValueError(
                f"observation of agent {agent!r}: expected shape ({self.layout.obs_dim},), "
                f"got {obs.shape}"
            )
        ctrl = self._agents.get(agent)
        if ctrl is None:
            ctrl = self._agents[agent] = self._new_controller()
            ctrl.reset((1, 1))
        action, self.last_terms[agent] = self._step(ctrl, obs.reshape(1, 1, -1))
        return action[0, 0].astype(out_dtype, copy=False)

    def __call__(self, observations: np.ndarray) -> np.ndarray:
        """Batched: ``obs`` of shape (..., obs_dim), e.g. (B, N, obs_dim) -> (B, N, 1 + M).

        The batch shape is fixed by the first call after :meth:`reset`.
        """
        obs = np.asarray(observations, dtype=float)
        if obs.ndim < 2 or obs.shape[-1] != self.layout.obs_dim:
            raise ValueError(
                f"observations: expected shape (B, N, {self.layout.obs_dim}), got {obs.shape}"
            )
        shape = obs.shape[:-1]
        if self._batch is None:
            ctrl = self._new_controller()
            ctrl.reset(shape)
            self._batch = (ctrl, shape)
        ctrl, known = self._batch
        if shape != known:
            raise ValueError(
                f"observations: batch shape {shape} differs from {known} of the running "
                "episode; call reset() first"
            )
        action, self.last_batch_terms = self._step(ctrl, obs)
        return action

    def _inbox(self, obs: np.ndarray) -> Inbox:
        inbox = self.layout.inbox(obs)
        m = self.layout.message_dim
        if m == MESSAGE_DIM:
            return inbox
        if m > MESSAGE_DIM:
            return dataclasses.replace(inbox, message=inbox.message[..., :MESSAGE_DIM])
        # no (full) message channel: only reachable without neighbours or for a
        # controller that does not read messages
        return dataclasses.replace(inbox, message=np.zeros(inbox.pitch.shape + (MESSAGE_DIM,)))

    def _step(self, ctrl: Any, obs: np.ndarray) -> tuple[np.ndarray, ControlTerms]:
        terms = ctrl.compute(self.layout.own_measurements(obs), self._inbox(obs), self.dt)
        return self._action(ctrl, terms, obs.shape[:-1]), terms

    def _action(self, ctrl: Any, terms: ControlTerms, shape: tuple[int, ...]) -> np.ndarray:
        action = np.zeros(shape + (self.action_dim,))
        action[..., 0] = np.clip(terms.rudder / self.rudder_limit, -1.0, 1.0)
        m = min(self.layout.message_dim, MESSAGE_DIM)
        if m:
            action[..., 1:1 + m] = ctrl.message()[..., :m]
        return action

    def __repr__(self) -> str:
        return (f"{type(self).__name__}(layout={self.layout}, dt={self.dt}, "
                f"rudder_limit={self.rudder_limit:.6g})")


def _replace_rows(state: Any, fresh: Any, mask: np.ndarray) -> None:
    """Set ``state``'s arrays to ``fresh``'s where ``mask`` (over the first axis) holds."""

    def mix(old: np.ndarray, new: np.ndarray) -> np.ndarray:
        m = mask.reshape(mask.shape + (1,) * (old.ndim - 1))
        return np.where(m, new, old)

    for f in dataclasses.fields(state):
        old = getattr(state, f.name)
        if isinstance(old, dict):
            setattr(state, f.name, {k: mix(v, getattr(fresh, f.name)[k]) for k, v in old.items()})
        else:
            setattr(state, f.name, mix(old, getattr(fresh, f.name)))


class SMCPolicy(ScriptedPolicy):
    """The paper's coordinated depth SMC, eqs. (15)-(37), as a policy.

    Parameters
    ----------
    model, layout, dt, rudder_limit
        See :class:`ScriptedPolicy`.
    depth, smc
        :class:`DepthLoopGains` and :class:`SMCGains` (defaults: the paper's gains).

    Reads from its observation: own u, w, q, z, theta; the leader block (a_i0, z_d,
    dz_d/dt); each slot's weight, depth, depth rate, pitch, pitch rate and message
    (theta_d,j and its rate).  Sends: its pitch reference theta_d and rate for the
    next step.
    """

    def __init__(
        self, *, model: PitchModel | Vehicle, layout: ObservationLayout, dt: float,
        rudder_limit: float, depth: DepthLoopGains = _DEPTH,
        smc: SMCGains = _SMC,
    ) -> None:
        super().__init__(model=model, layout=layout, dt=dt, rudder_limit=rudder_limit)
        _check_type("depth", depth, DepthLoopGains)
        _check_type("smc", smc, SMCGains)
        self.depth, self.smc = depth, smc
        if type(self) is SMCPolicy:
            self._warn_outside_envelope()

    def uses_default_gains(self) -> bool:
        return (self.depth == _DEPTH
                and dataclasses.replace(self.smc, boundary_layer=0.0) == _SMC)

    def _warn_graph(self, config: Any) -> None:
        graph = getattr(config, "comm_graph", None)
        if self.smc.boundary_layer == 0.0 and graph is not None and not graph.is_acyclic:
            warnings.warn(
                f"{type(self).__name__}: the sign-switching law (boundary_layer = 0) on a "
                "graph with a directed cycle among the vehicles: on a 5-vehicle leader ring "
                "the paper's ASMC ended 10 of 16 episodes early (surfaced or too deep; "
                "docs/baselines.md).  Use the boundary layer ('asmc-bl', 'smc-bl') or pass "
                "smc= explicitly.", EnvelopeWarning, stacklevel=3)

    def _new_controller(self) -> SlidingModeController:
        return SlidingModeController(self.model, depth=self.depth, smc=self.smc)


class ASMCPolicy(SMCPolicy):
    """The paper's adaptive SMC, eqs. (64)-(65), as a policy.

    ``adaptation.adaptation_signal``: ``"xi"`` (default; ``(L^{-1} S)_i``, which vehicle i
    computes from its own data) or ``"surface"`` are local.  ``"centralised"`` (the
    proof's ``(L^{-T} S)_i``, :func:`~auv_coord_env.control.smc.paper_adaptation_signal`)
    needs every vehicle's surface: pass ``follower_laplacian`` (the graph's
    ``normalized_laplacian[1:, 1:]``, (N, N)); the policy then acts only through the
    batched call, on whole fleets (B, N, obs_dim), and reads every agent's observation
    of a world: a centralised reference (the reproduction's variant), not a policy a
    vehicle could run.
    """

    def __init__(
        self, *, model: PitchModel | Vehicle, layout: ObservationLayout, dt: float,
        rudder_limit: float, depth: DepthLoopGains = _DEPTH,
        smc: SMCGains = _SMC, adaptation: AdaptationGains = _ADAPTATION,
        follower_laplacian: np.ndarray | None = None,
    ) -> None:
        super().__init__(model=model, layout=layout, dt=dt, rudder_limit=rudder_limit,
                         depth=depth, smc=smc)
        _check_type("adaptation", adaptation, AdaptationGains)
        central = adaptation.adaptation_signal == "centralised"
        if central and follower_laplacian is None:
            raise ValueError(
                "adaptation.adaptation_signal: 'centralised' solves (L^-T S)_i over the "
                "whole fleet and cannot be computed from one agent's observation; pass "
                "follower_laplacian= (graph.normalized_laplacian[1:, 1:]) for the centralised "
                "reference, or use 'xi' (L^-1 S, computed locally) or 'surface'"
            )
        if follower_laplacian is not None:
            lf = np.asarray(follower_laplacian, dtype=float)
            if not central:
                raise ValueError("follower_laplacian: only used with "
                                 "adaptation_signal='centralised'")
            if lf.ndim != 2 or lf.shape[0] != lf.shape[1] or not np.isfinite(lf).all():
                raise ValueError(f"follower_laplacian: expected a finite (N, N) matrix, got "
                                 f"shape {lf.shape}")
            follower_laplacian = lf
        self.adaptation = adaptation
        self.follower_laplacian = follower_laplacian
        self._warn_outside_envelope()

    def uses_default_gains(self) -> bool:
        return super().uses_default_gains() and self.adaptation == _ADAPTATION

    def act_one(self, agent: str, observation: np.ndarray) -> np.ndarray:
        if self.follower_laplacian is not None:
            raise ValueError("adaptation_signal='centralised' needs every vehicle's surface: "
                             "call the policy on whole fleets, policy(obs) with obs (B, N, ...)")
        return super().act_one(agent, observation)

    def _step(self, ctrl: Any, obs: np.ndarray) -> tuple[np.ndarray, ControlTerms]:
        lf = self.follower_laplacian
        if lf is None:
            return super()._step(ctrl, obs)
        if obs.shape[-2] != lf.shape[0]:
            raise ValueError(f"observations: {obs.shape[-2]} agents per world, but "
                             f"follower_laplacian is for {lf.shape[0]}")
        own, inbox = self.layout.own_measurements(obs), self._inbox(obs)
        sigma = paper_adaptation_signal(ctrl.loop_terms(own, inbox)["s"], lf)
        terms = ctrl.compute(own, inbox, self.dt, sigma=sigma)
        return self._action(ctrl, terms, obs.shape[:-1]), terms

    def _new_controller(self) -> AdaptiveSlidingModeController:
        return AdaptiveSlidingModeController(
            self.model, depth=self.depth, smc=self.smc, adaptation=self.adaptation
        )


class GroupedSMCPolicy(ScriptedPolicy):
    """SMC / adaptive SMC policies of several worlds flown as one batched controller.

    ``policies[b]`` (an :class:`SMCPolicy` or :class:`ASMCPolicy`) flies world ``b`` of
    the batched call ``policy(obs)``, ``obs`` of shape (B, N, obs_dim) with
    ``B = len(policies)``: the actions and ``last_batch_terms`` are those of flying each
    policy on its own world (``experiments.rollout.PerWorld``), computed by one
    :class:`~auv_coord_env.control.smc.GroupedSlidingModeController` instead of B
    controllers (the reproduction's variants: ``tests/test_reproduce.py`` checks the two
    paths against each other).  The policies must share the nominal model, the layout,
    ``dt``, the rudder limit and the depth-loop gains; their SMC and adaptation gains
    (boundary layer, adaptation signal: the centralised one included) may differ.
    Batched calls only.  ``backend``: the controller's step, compiled (``"auto"``: with
    numba installed) or numpy (``"numpy"``), see ``GroupedSlidingModeController``.
    """

    def __init__(self, policies: Sequence[SMCPolicy], *, backend: str = "auto") -> None:
        if backend not in ("auto", "numba", "numpy"):
            raise ValueError(f"backend: expected 'auto', 'numba' or 'numpy', got {backend!r}")
        self.backend = backend
        self.policies = list(policies)
        if not self.policies:
            raise ValueError("policies: need at least one")
        for p in self.policies:
            _check_type("policies[...]", p, SMCPolicy)
        first = self.policies[0]
        for p in self.policies[1:]:
            if (p.model, p.layout, p.dt, p.rudder_limit, p.depth) != (
                    first.model, first.layout, first.dt, first.rudder_limit, first.depth):
                raise ValueError("policies: must share the model, layout, dt, rudder_limit "
                                 "and depth gains (only smc / adaptation may differ)")
        super().__init__(model=first.model, layout=first.layout, dt=first.dt,
                         rudder_limit=first.rudder_limit)
        #: world -> the follower Laplacian of its centralised adaptation (or None)
        self._laplacians = [getattr(p, "follower_laplacian", None) for p in self.policies]

    def uses_default_gains(self) -> bool:
        return all(p.uses_default_gains() for p in self.policies)

    def _new_controller(self) -> GroupedSlidingModeController:
        return GroupedSlidingModeController([p._new_controller() for p in self.policies],
                                            backend=self.backend)

    def act_one(self, agent: str, observation: np.ndarray) -> np.ndarray:
        raise ValueError("GroupedSMCPolicy flies whole worlds: call policy(obs) with obs "
                         f"({len(self.policies)}, N, obs_dim)")

    def _step(self, ctrl: Any, obs: np.ndarray) -> tuple[np.ndarray, ControlTerms]:
        own, inbox = self.layout.own_measurements(obs), self._inbox(obs)
        sigma = None
        if any(lf is not None for lf in self._laplacians):
            for lf in self._laplacians:
                if lf is not None and obs.shape[-2] != lf.shape[0]:
                    raise ValueError(f"observations: {obs.shape[-2]} agents per world, "
                                     f"but follower_laplacian is for {lf.shape[0]}")
            sigma = self._centralised_signal
        terms = ctrl.compute(own, inbox, self.dt, sigma=sigma)
        return self._action(ctrl, terms, obs.shape[:-1]), terms

    def _centralised_signal(self, s: np.ndarray) -> np.ndarray:
        """The proof's ``(L^-T S)_i`` in the centralised worlds (0 elsewhere), each world
        solved on its own as :meth:`ASMCPolicy._step` does."""
        out = np.zeros_like(s)
        for b, lf in enumerate(self._laplacians):
            if lf is not None:
                out[b:b + 1] = paper_adaptation_signal(s[b:b + 1], lf)
        return out
