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

The task - observation layout, reward, termination - is :mod:`.task` (its one
definition; the baselines decode observations with its :class:`~.task.ObservationLayout`).
The numpy code here is the reference implementation of a step; with numba installed
and no fault configured the fused kernel of :mod:`.fused` does the same in one call.
What a step returns is a :class:`~.results.StepResult`.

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
from collections.abc import Sequence

import numpy as np

from ..comms import SlotTable
from ..dynamics.integrate import step as plant_step
from ..dynamics.kernel import fast_step as compiled_plant_step
from ..dynamics.plant import (
    THETA,
    PlantCoefficients,
    Q,
    X,
    Z,
    coefficients,
    depth_rate,
    level_flight_state,
)
from ..faults.network import Network
from ..streams import Streams, as_streams, is_streams
from .config import EnvConfig
from .fused import FusedStep, resolve_backend
from .results import NonFiniteActions, StepResult
from .task import (
    ROW_PITCH_ERROR,
    ROW_Z_TILDE,
    ObservationLayout,
    TaskParams,
    integrate_memory,
    memory_size,
    observed_depth_error,
    step_lowpass,
    termination_codes,
    write_rewards,
)

#: What a reset draws from: a generator, one per world, or Streams (None: nothing drawn).
RandomSource = np.random.Generator | Sequence[np.random.Generator] | Streams | None

__all__ = ["FleetCore"]

_FLOAT64 = np.dtype(np.float64)


class FleetCore:
    """B worlds of N vehicles: plant state, actuators, messages, clocks.

    Parameters
    ----------
    config
        The validated :class:`~.config.EnvConfig`.
    n_worlds
        B >= 1.
    backend
        ``"auto"`` (default: the fused numba step when numba is installed and no fault
        is configured, else numpy), ``"numba"`` (raises ImportError without numba,
        ValueError with faults) or ``"numpy"``.  Both paths give the same results
        (``tests/test_fast_path.py``).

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
    layout : ObservationLayout
        The observation layout (K slots, M message floats).
    task : TaskParams
        The task's limits, error scales and reward weights.
    schedule : ndarray, shape (2, E + 1)
        z_d [m] and dz_d/dt [m/s] at every step index 0..E (E = episode_steps).
    network : Network or None
        The communication fault model (None: ideal delivery through ``slots``);
        ``network.status()`` has the full link state of the last delivery.
    disturbances : DisturbanceState or None
        The runtime disturbance state (None: no disturbance configured).
    true_vehicles : ndarray of Vehicle, shape (B, N), or None
        The plants drawn by the model mismatch at the last reset (None: the
        nominal ``vehicles``).
    fused : FusedStep or None
        The fused numba step when ``backend_used == "numba"``.
    backend_used : str
        ``"numba"`` or ``"numpy"``; see :meth:`set_backend`.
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
                self.graph, faults=config.link_faults, topology=config.topology.schedule(),
                dt=config.control_dt, n_slots=config.n_slots, batch_shape=(B,),
            )
            self.slots = self.network.slots
        else:
            self.slots = SlotTable.from_graph(self.graph, config.n_slots)
        self.layout = ObservationLayout(self.slots.n_slots, config.message_dim,
                                        memory_size(config.observation_memory))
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
            self.schedule = np.full((2, E + 1), sched.depths[0])
            self.schedule[1] = 0.0
        else:
            self.schedule = np.array([sched(t) for t in np.arange(E + 1) * self.dt]).T.copy()

        # graph constants used by the reward (the true states, not the inbox)
        self.leader_connected = self.graph.leader_connected.astype(float)  # (N,)
        self.task = TaskParams(
            max_depth=config.max_depth, max_pitch=config.max_pitch,
            depth_error_scale=config.depth_error_scale,
            pitch_error_scale=config.pitch_error_scale, weights=config.reward_weights,
            team=config.team_reward, reward_model=config.reward_model,
            depth_band=config.depth_band_scale,
        )
        self._leader = self.graph.leader_connected.astype(bool)  # (N,) for the team term

        # faults: nothing of them exists when they are off (the ideal fast path)
        dist = config.disturbances
        self.disturbances = dist.make_state() if dist.enabled else None
        mm = config.model_mismatch
        self._mismatch = mm if mm.enabled else None
        self.true_vehicles: np.ndarray | None = None
        if self._mismatch is not None:
            self.true_vehicles = np.empty((B, N), dtype=object)
            for b in range(B):
                self.true_vehicles[b] = list(vehicles)
        self._faulty = config.faults_enabled
        # A measurement with noise or a delivery with memory is made once per
        # reset/step and kept; snapshot() returns the kept observation.
        self._kept_obs = self.network is not None or dist.sensor_noise.enabled
        self._obs: np.ndarray | None = None
        self._disconnected: np.ndarray | None = None
        self._isolated: np.ndarray | None = None

        self.x = np.zeros((B, N, 6))
        self.rudder = np.zeros((B, N))
        self.message = np.zeros((B, N, M))
        self.steps = np.zeros(B, dtype=np.int64)
        # the ``integral`` observation memory (B, N) [m s] (task.integrate_memory) and
        # the ``integral_lowpass`` filters (B, N, F, 2) [m, m/s] (task.step_lowpass)
        self.memory = np.zeros((B, N)) if self.layout.memory else None
        n_filters = self.layout.n_lowpass
        self.lowpass = np.zeros((B, N, n_filters, 2)) if n_filters else None
        self._initialised = False
        self._action_shape = (B, N, self.action_dim)
        self.fused: FusedStep | None = None
        self.backend_used = "numpy"
        self.set_backend(backend)

    def set_backend(self, backend: str) -> str:
        """Choose the step path (see the class docstring); returns the one used.

        May be called at any time: the state is shared by both paths.
        """
        used = resolve_backend(backend, self._faulty)
        self._plant_backend = "numpy" if backend == "numpy" else "auto"  # the faulty path's
        self.fused = None
        if used == "numba":
            self.fused = FusedStep(
                plant=self.plant, slots=self.slots, edges=self.graph.edges,
                leader_connected=self.leader_connected, rudder_limit=self.rudder_limit,
                schedule=self.schedule, params=self.task, dt=self.dt, substeps=self.substeps,
                n_worlds=self.n_worlds, message_dim=self.message_dim,
                memory=self.layout.memory,
            )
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
    def initial_depths(self, rng: np.random.Generator | Streams | None, n: int) -> np.ndarray:
        """Initial depths for ``n`` worlds, shape (n, N) [m]; draws from ``rng`` only
        (a Generator, or the :class:`~auv_coord_env.streams.Streams` of those worlds)."""
        cfg = self.config
        if cfg.initial_depths is not None:
            return np.broadcast_to(np.asarray(cfg.initial_depths), (n, self.n_vehicles))
        if not is_streams(rng):
            raise TypeError(f"rng: expected a numpy.random.Generator, got {type(rng).__name__}")
        assert cfg.initial_depth_range is not None
        lo, hi = cfg.initial_depth_range
        return as_streams(rng, n).uniform(lo, hi, (n, self.n_vehicles))

    def reset(self, rng: RandomSource,
              mask: np.ndarray | None = None,
              depths: np.ndarray | None = None) -> StepResult:
        """Reset the worlds in ``mask`` (all when None) and return the result of all worlds
        (the current observation, a neutral outcome).

        Parameters
        ----------
        rng
            The env's generator; every random draw comes from it (may be None
            only when the initial depths are fixed or given and no fault is on).
            Or one generator per world (a sequence of B, or
            :class:`~auv_coord_env.streams.WorldStreams`): world b's draws, now and at
            every later step, then come from its own generator only, so the B worlds
            draw what B one-world cores seeded with those generators draw (the
            benchmark flies its seeded episodes as one batch this way).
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

    def _reset_state(self, rng: RandomSource, mask: np.ndarray | None = None,
                     depths: np.ndarray | None = None) -> None:
        """``reset`` without building the result."""
        m = np.ones(self.n_worlds, dtype=bool) if mask is None else np.asarray(mask, dtype=bool)
        if m.shape != (self.n_worlds,):
            raise ValueError(f"mask: expected shape ({self.n_worlds},), got {m.shape}")
        streams = None if rng is None else as_streams(rng, self.n_worlds)
        if self._faulty and streams is None:
            raise TypeError(
                "rng: the config has faults, which draw from the env's generator; expected a "
                f"numpy.random.Generator, got {type(rng).__name__}"
            )
        if self._faulty and not self._initialised:
            m = np.ones(self.n_worlds, dtype=bool)  # fault states exist for all worlds or none
        every = bool(m.all())
        n = int(m.sum())
        # the reset worlds' own draws (a per-world stream: theirs only)
        sub = None if streams is None else streams.subset(m)
        if n:
            if depths is None:
                z0 = self.initial_depths(sub, n)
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
                assert sub is not None and self.true_vehicles is not None
                drawn = self._draw_plants(sub, n)
                self.true_vehicles[m] = drawn
                self.plant = self._plant_with(m, every, drawn)
                if self.config.initial_speed is None:  # each plant's own cruise speed
                    speed = np.vectorize(lambda v: v.cruise_speed, otypes=[float])(drawn)
            x0 = level_flight_state((n, self.n_vehicles), speed, z0)
            x0[..., X] = self._x0_along
            x0[..., THETA] = self.config.initial_pitch
            self.x[m] = x0
            self.rudder[m] = 0.0
            self.message[m] = 0.0
            self.steps[m] = 0
            if self.memory is not None:
                self.memory[m] = 0.0
            if self.lowpass is not None:
                self.lowpass[m] = 0.0
            if self.disturbances is not None:
                assert streams is not None
                self.disturbances.reset(streams, (self.n_worlds, self.n_vehicles),
                                        None if every else m)
            if self.network is not None:
                assert streams is not None
                self.network.reset(streams, None if every else m)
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
        assert self.true_vehicles is not None  # only called with a model mismatch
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

    def _draw_plants(self, rng: Streams, n: int) -> np.ndarray:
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
            Raise :class:`~.results.NonFiniteActions` (nothing changed) instead if an
            action is not finite; the shells use it (and name the agent); on the fused
            path the check costs nothing extra.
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
        if self.fused is not None:
            extended = self.task.extended
            before = self.rudder.copy() if extended else None
            res, n_bad = self.fused.step(
                self.x, self.rudder, self.message, self.steps,
                a if a.flags.c_contiguous else np.ascontiguousarray(a), self.plant,
                check_finite)
            if n_bad and check_finite:  # nothing was changed
                raise NonFiniteActions(a)
            if extended:  # the kernel has the v0 terms only: the task layer's reward
                assert before is not None
                with np.errstate(over="ignore", invalid="ignore"):
                    self._rewards(res, before)
            if self.memory is not None:
                self._step_memory(res)
            return res
        if check_finite and not np.isfinite(a).all():
            raise NonFiniteActions(a)
        a = np.clip(a, -1.0, 1.0)
        command = a[..., 0] * self.rudder_limit
        before = self.rudder.copy()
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
            res = self._snapshot()
            reason = termination_codes(self.x, self.task)
            res.reason[:] = reason
            res.done[0] = terminated = reason != 0
            res.done[1] = (self.steps >= self.episode_steps) & ~terminated
            self._rewards(res, before)
        if self.memory is not None:
            self._step_memory(res)
        return res

    def _rewards(self, res: StepResult, before: np.ndarray) -> None:
        """The reward rows of ``res`` (:func:`~.task.write_rewards`, true states);
        ``before`` (B, N) the actual rudder at the start of the step."""
        zd = self.desired()[0]
        write_rewards(res.table, self.task, self.rudder / self.rudder_limit, res.done[0],
                      depth_error=self.x[..., Z] - zd[:, None], leader=self._leader,
                      rudder_change=(self.rudder - before) / self.rudder_limit)

    def _step_memory(self, res: StepResult) -> None:
        """Advance the memory by the step's observed error; write it into ``res.obs``
        (both backends: the kernels leave those columns to this)."""
        assert self.memory is not None
        with np.errstate(invalid="ignore"):
            error = observed_depth_error(self.layout, res.obs)
            integrate_memory(self.memory, error, self.dt)
            if self.lowpass is not None:
                step_lowpass(self.lowpass, error, self.dt)
        self._write_memory(res.obs)

    def _write_memory(self, obs: np.ndarray, worlds: np.ndarray | None = None) -> None:
        """Write the current memory into ``obs`` (of all worlds, or of ``worlds``)."""
        if self.memory is None:
            return
        parts = [self.memory[..., None]]
        if self.lowpass is not None:
            parts.append(self.lowpass.reshape(self.lowpass.shape[:2] + (-1,)))
        values = np.concatenate(parts, axis=-1) if len(parts) > 1 else parts[0]
        if worlds is None:
            obs[..., self.layout.memory_slice] = values
        else:
            obs[worlds, :, self.layout.memory_slice] = values[worlds]

    def reset_into(self, result: StepResult, rng: np.random.Generator | None,
                   mask: np.ndarray) -> None:
        """Autoreset: reset the worlds in ``mask`` and write their first observation into
        ``result`` with a neutral outcome, in place.

        The same as ``result.replace_worlds(mask, self.reset(rng, mask))``, which is
        what the numpy path does; the fused path observes only the reset worlds.
        """
        if self.fused is None:
            result.replace_worlds(mask, self.reset(rng, mask))
            return
        m = np.asarray(mask, dtype=bool)
        self._reset_state(rng, m)
        idx = np.flatnonzero(m)
        self.fused.observe_into(self.x, np.ascontiguousarray(self.message), self.steps,
                                idx, result)
        self._write_memory(result.obs, idx)

    def _disturbed_plant_step(self, command: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
        """The plant step with actuator delay, external forces and the water velocity
        (current and wave orbital velocity), held over it.  On the compiled kernel
        (``dynamics.kernel.fast_step``: equal to the numpy step to ~1e-12, per-world
        plants included) where numba is installed, unless the core was built with
        ``backend="numpy"``."""
        ext = cur = None
        d = self.disturbances
        if d is not None:
            spec = self.config.disturbances
            if spec.has_external:
                ext = d.external(self.t[:, None], self.x)
            if spec.has_water_velocity:
                cur = d.water_velocity(self.t[:, None], self.x)
            command = d.actuator(command)
        return compiled_plant_step(self.x, self.rudder, command, self.plant, self.dt,
                                   self.substeps, external=ext, current=cur,
                                   backend=self._plant_backend)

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
            inbox = net.deliver(self.t, *args, mask=mask)
            connected = (inbox.leader_weight > 0.0).astype(float)
            # the two flags the results carry (status() also builds A* and more: ~0.3 ms)
            self._disconnected, self._isolated = net.disconnected, net.isolated
        obs = self.layout.encode(xm, connected, inbox)
        if mask is None or self._obs is None:
            self._obs = obs
        else:
            kept = self._obs.copy()  # a returned result may hold the old array
            kept[mask] = obs[mask]
            self._obs = kept

    # ------------------------------------------------------------- internals
    def desired(self) -> tuple[np.ndarray, np.ndarray]:
        """(z_d, dz_d/dt) of each world now, shape (B,) each [m, m/s]."""
        k = np.minimum(self.steps, self.episode_steps)  # a finished world may be stepped once
        return self.schedule[0, k], self.schedule[1, k]

    def snapshot(self) -> StepResult:
        """The observation and coordinated errors of the current state with a neutral
        outcome (no side effects).

        With sensor noise or communication faults the observation is the one
        made at the last reset/step (measuring again would draw new noise and
        advance the network); without, it is computed from the current state.
        """
        if self.fused is not None:
            res = self.fused.observe(np.ascontiguousarray(self.x),
                                     np.ascontiguousarray(self.message), self.steps)
            self._write_memory(res.obs)
            return res
        with np.errstate(over="ignore", invalid="ignore"):
            res = self._snapshot()
        if self._kept_obs:
            res.obs = res.obs.copy()
        self._write_memory(res.obs)
        return res

    def _snapshot(self) -> StepResult:
        x = self.x
        zd, zd_rate = self.desired()
        z, th = x[..., Z], x[..., THETA]
        disconnected = isolated = None
        if self._kept_obs:
            assert self._obs is not None
            obs = self._obs
            if self.network is not None:
                disconnected, isolated = self._disconnected, self._isolated
        else:
            inbox = self.slots.deliver(z, depth_rate(x), th, x[..., Q], self.message, zd, zd_rate)
            obs = self.layout.encode(x, self.leader_connected, inbox)
        # Coordinated errors of the true states, eq. (15) and e = L theta (leader
        # depth z_d, leader pitch 0), through the graph's own neighbour average.
        zero = np.zeros((self.n_worlds, 1))
        errors = np.empty((2, self.n_worlds, self.n_vehicles))
        errors[ROW_Z_TILDE - ROW_Z_TILDE] = z - self.graph.neighbour_average(
            np.concatenate([zd[:, None], z], axis=-1))
        errors[ROW_PITCH_ERROR - ROW_Z_TILDE] = th - self.graph.neighbour_average(
            np.concatenate([zero, th], axis=-1))
        return StepResult.neutral(obs, errors, np.stack([self.t, zd]), disconnected,
                                  isolated)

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
