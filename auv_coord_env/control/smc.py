"""The paper's depth-pitch double-loop controllers: SMC (Sec. 3) and adaptive SMC (Sec. 4).

Each vehicle's controller uses only its own measurements and its :class:`Inbox`
(what its in-neighbours and, where connected, the virtual leader sent).  The
code is batched: own measurements have shape ``(B, N)``.

Interpretations of the paper (each argued in ``docs/paper_mapping.md``):

* (18)/(24): the angle of attack is ``alpha = atan2(w, u)``; with it
  ``z_dot = -V sin(theta - alpha)`` holds exactly for the kinematics (8).  The
  paper's ``arctan(-w/u)`` has the wrong sign for NED.
* (24)/(25): the exact ``arcsin`` is kept, fed with the saturated depth error of
  (25); ``|mu|`` is limited to ``sin(max_path_angle)`` (the guard for |mu| > 1).
* (26)-(31): ``theta_d`` is the filter output of (26) in the depth loop, while
  (28) calls the neighbour-weighted pitch ``theta_d`` as well.  We define the
  coordinated pitch error on the *pitch tracking errors*
  ``eps_i = theta_i - theta_d,i``:  ``e_i = eps_i - sum_j a_ij eps_j`` with
  ``eps_0 = 0`` for the virtual leader, i.e. ``e = L (theta - theta_d)``.
  This is (30) and (31) at once; the literal ``e = L theta`` would make the
  followers copy the first vehicle's pitch and keep their initial depth offsets.
* (34)/(37): the neighbours' accelerations ``sum_j a_ij eps_ddot_j`` are dropped,
  as in the paper, and act as a matched disturbance that the switching gain
  must dominate; the neighbours' rates (the paper's ``Lambda L q``) are kept.
* (37): ``c = 1/b`` with the nominal ``b``.  Since ``M_delta < 0`` makes
  ``b < 0``, ``c < 0`` (the paper's ``c_i > 0`` cannot hold).
* (65): the adaptation law is sign-corrected for ``b < 0``
  (``c_hat_dot = -k2 sgn(b) sigma X``) and the Lyapunov function uses ``|b|``.
  Which ``sigma`` (the signal each vehicle adapts on): the proof (66)-(72) has the
  cross term ``S^T L^{-1} (a_tilde_j y_j)``, i.e. per vehicle ``(L^{-T} S)_i``: a
  column of ``L^{-1}``, so vehicle i needs the surfaces of the vehicles *downstream*
  of it (those that listen to it): not distributed.  And with ``V = S^T L^{-1} S / 2``
  the paper's ``V_dot = S^T L^{-1} S_dot`` holds only for a symmetric ``L^{-1}``; in
  general ``V_dot = S^T sym(L^{-1}) S_dot`` (``sym(A) = (A + A^T) / 2``; ``L^{-1}`` is
  lower triangular for the Figure-1 chain, and ``V`` need not be positive definite:
  docs/paper_mapping.md).  Options (``AdaptationGains.adaptation_signal``):
  ``"xi"`` (default) ``sigma = L^{-1} S = xi`` with ``xi_i = eps_dot_i + lambda eps_i``
  (eqs. (48)-(54)), which vehicle i computes from its own data: distributed, but
  *not* the proof's term (a row of ``L^{-1}``, not a column); ``"centralised"`` the
  proof's ``(L^{-T} S)_i`` (:func:`paper_adaptation_signal`, solved over the whole
  fleet: only for the core simulator); ``"surface"`` ``sigma_i = s_i``, the usual
  decentralised law.  ``docs/reproduction.md`` measures the first two.
* Anti-windup (optional, ``AdaptationGains.anti_windup_limit``): the rudder
  saturates in the reaching phase, but (65) integrates the unsaturated ``X``;
  with a finite limit the adaptation of a vehicle pauses while its command
  exceeds it (conditional integration).  Off by default.
* Parameter projection keeps ``c_hat`` of the nominal sign and within
  ``c_bounds`` times the nominal value, and ``N_hat`` within ``[0, n_max]``;
  an optional dead zone pauses adaptation while ``|s_i|`` is small (standard
  robustness modifications: with ``sgn`` switching ``|s|`` never reaches 0 in
  discrete time, so an unprojected ``N_hat`` would grow without bound).

What a vehicle sends (its packet, :mod:`auv_coord_env.comms`): depth, depth
rate, pitch, pitch rate, and as its two message floats its pitch reference
``theta_d`` and reference rate ``theta_dot_d`` for the *next* step, scaled by
:data:`MESSAGE_SCALE` into [-1, 1].  Neighbours reconstruct ``eps_j`` and
``eps_dot_j`` from these.
"""

from __future__ import annotations

import math
from collections.abc import Callable, Sequence
from dataclasses import dataclass, field

import numpy as np

from ..comms import Inbox
from ..dynamics.vehicle import PitchModel
from .depth_loop import coordinated_depth_reference, pitch_command

__all__ = [
    "MESSAGE_DIM",
    "MESSAGE_SCALE",
    "AdaptationGains",
    "AdaptiveSlidingModeController",
    "ControlTerms",
    "DepthLoopGains",
    "GroupedSlidingModeController",
    "OwnMeasurements",
    "SMCGains",
    "SlidingModeController",
    "critically_damped_step",
    "decode_message",
    "encode_message",
    "paper_adaptation_signal",
]

MESSAGE_DIM = 2
#: [rad, rad/s]: theta_d and theta_dot_d are sent divided by these (so |m| <= 1).
MESSAGE_SCALE = np.array([math.pi / 2, math.pi / 2])


def encode_message(theta_d: np.ndarray, theta_d_rate: np.ndarray) -> np.ndarray:
    """Pack the pitch reference into the message channel, shape (..., 2)."""
    return np.stack([theta_d / MESSAGE_SCALE[0], theta_d_rate / MESSAGE_SCALE[1]], axis=-1)


def decode_message(message: np.ndarray) -> tuple[np.ndarray, np.ndarray]:
    """Inverse of :func:`encode_message`: (theta_d, theta_d_rate)."""
    return message[..., 0] * MESSAGE_SCALE[0], message[..., 1] * MESSAGE_SCALE[1]


def _positive(obj: object, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (np.all(np.isfinite(value)) and np.all(np.asarray(value) > 0)):
            raise ValueError(f"{name}: must be finite and > 0, got {value!r}")


def _nonnegative(obj: object, *names: str) -> None:
    for name in names:
        value = getattr(obj, name)
        if not (np.all(np.isfinite(value)) and np.all(np.asarray(value) >= 0)):
            raise ValueError(f"{name}: must be finite and >= 0, got {value!r}")


@dataclass(frozen=True)
class DepthLoopGains:
    """Outer (depth) loop, eqs. (15)-(26).

    lambda_z [1/s]: depth-error decay rate of (19) (paper: 0.05).
    phi_z [m]: saturation width Phi_z of (25) (paper: not given; we use 10 m,
    i.e. at most lambda_z * phi_z = 0.5 m/s commanded depth rate).
    omega_theta [rad/s]: natural frequency of the critically damped reference
    filter (26) (paper: not given; 0.5 rad/s, between the depth loop's 0.05 and
    the pitch surface's lambda = 1).
    max_path_angle [rad]: guard for (24): |mu| <= sin(max_path_angle) (30 deg).
    """

    lambda_z: float = 0.05
    phi_z: float = 10.0
    omega_theta: float = 0.5
    max_path_angle: float = math.radians(30.0)

    def __post_init__(self) -> None:
        _positive(self, "lambda_z", "phi_z", "omega_theta")
        if not 0 < self.max_path_angle < math.pi / 2:
            raise ValueError(
                f"max_path_angle: must be in (0, pi/2) rad, got {self.max_path_angle!r}"
            )


@dataclass(frozen=True)
class SMCGains:
    """Inner (pitch) loop, eqs. (33)-(37).

    lam [1/s]: sliding-surface slope lambda_i (paper: 1).
    t [1/s]: proportional reaching gain t_i of (36) (paper: 0.05).
    k [rad/s^2]: switching gain k_i of (36) (paper: 10).
    n [rad/s^2]: robust gain N of (37) for the disturbance bound (paper: not
    given; 0).  For the adaptive law it is the initial N_hat.
    boundary_layer [rad/s]: 0 (default, the paper's sgn) or the width phi of
    sat(s/phi) replacing sgn(s).
    """

    lam: float = 1.0
    t: float = 0.05
    k: float = 10.0
    n: float = 0.0
    boundary_layer: float = 0.0

    def __post_init__(self) -> None:
        _positive(self, "lam")
        _nonnegative(self, "t", "k", "n", "boundary_layer")


@dataclass(frozen=True)
class AdaptationGains:
    """Adaptation laws (65) with projection; the paper gives no values.

    k1: rates for a1..a5 (shape (5,)), k2 for c_hat, k3 for N_hat.
    c_bounds: c_hat stays within [c_bounds[0], c_bounds[1]] times the nominal c.
    n_max [rad/s^2]: N_hat is projected onto [0, n_max].
    adaptation_deadzone [rad/s]: no adaptation while |s_i| is below it (0: off).
    adaptation_signal: "xi" (default, distributed: ``L^{-1} S``) | "centralised" (the
    proof's ``(L^{-T} S)_i``, needs the whole fleet) | "surface" (``s_i``); see the
    module docstring.
    anti_windup_limit [rad]: a vehicle's adaptation pauses while ``|c_hat X|``, its
    rudder command, exceeds this (conditional integration; set it to the rudder
    limit).  ``inf`` (default): off, the paper's law.
    """

    k1: tuple[float, float, float, float, float] = (0.05, 2.0, 2.0, 2.0, 1.0)
    k2: float = 0.002
    k3: float = 0.5
    c_bounds: tuple[float, float] = (0.25, 4.0)
    n_max: float = 10.0
    adaptation_deadzone: float = 0.0
    adaptation_signal: str = "xi"
    anti_windup_limit: float = math.inf

    def __post_init__(self) -> None:
        if len(self.k1) != 5:
            raise ValueError(f"k1: needs 5 rates (a1..a5), got {len(self.k1)}")
        _nonnegative(self, "k1", "k2", "k3", "n_max", "adaptation_deadzone")
        lo, hi = self.c_bounds
        if not (0 < lo <= 1 <= hi and math.isfinite(hi)):
            raise ValueError(f"c_bounds: need 0 < low <= 1 <= high < inf, got {self.c_bounds!r}")
        if not (isinstance(self.anti_windup_limit, (int, float))
                and self.anti_windup_limit > 0):  # also rejects NaN
            raise ValueError(
                f"anti_windup_limit: must be > 0 rad (inf: off), got {self.anti_windup_limit!r}"
            )
        if self.adaptation_signal not in ("xi", "centralised", "surface"):
            raise ValueError(
                "adaptation_signal: must be 'xi', 'centralised' or 'surface', "
                f"got {self.adaptation_signal!r}"
            )


@dataclass
class OwnMeasurements:
    """A vehicle's own sensors (Assumption 1), each shape (B, N)."""

    u: np.ndarray  # surge velocity [m/s] (Doppler log)
    w: np.ndarray  # heave velocity [m/s]
    q: np.ndarray  # pitch rate [rad/s]
    z: np.ndarray  # depth [m]
    theta: np.ndarray  # pitch [rad]

    @classmethod
    def from_state(cls, x: np.ndarray) -> OwnMeasurements:
        """From a plant state of shape (B, N, 6)."""
        return cls(u=x[..., 0], w=x[..., 1], q=x[..., 2], z=x[..., 4], theta=x[..., 5])


@dataclass
class ControlTerms:
    """Signals of one control step, for logging and figures; each shape (B, N)."""

    rudder: np.ndarray  # commanded rudder before the actuator [rad]
    depth_error: np.ndarray  # coordinated depth error z_tilde, eq. (15) [m]
    theta_f: np.ndarray  # pitch command, eq. (24)/(25) [rad]
    theta_d: np.ndarray  # filtered pitch reference, eq. (26) [rad]
    pitch_error: np.ndarray  # coordinated pitch error e, eq. (27)/(30) [rad]
    surface: np.ndarray  # sliding surface s, eq. (33) [rad/s]
    xi: np.ndarray  # own xi = eps_dot + lambda eps, eq. (48) [rad/s]


@dataclass
class _State:
    theta_d: np.ndarray
    theta_d_rate: np.ndarray
    extra: dict[str, np.ndarray] = field(default_factory=dict)


class SlidingModeController:
    """Coordinated depth SMC, eqs. (15)-(37), for a batch of vehicles.

    Parameters
    ----------
    model
        The controller's *nominal* pitch model (a1..a5, b), e.g.
        ``vehicle.pitch_model()``; the plant may differ (model uncertainty).
    depth, smc
        Gains, see :class:`DepthLoopGains` and :class:`SMCGains`.
    """

    def __init__(
        self,
        model: PitchModel,
        *,
        depth: DepthLoopGains | None = None,
        smc: SMCGains | None = None,
    ) -> None:
        if not isinstance(model, PitchModel):
            raise TypeError(f"model: expected a PitchModel, got {type(model).__name__}")
        if model.b == 0 or not np.isfinite(model.b):
            raise ValueError(
                f"model.b: rudder effectiveness must be finite and non-zero, got {model.b}")
        self.model = model
        self.depth = depth or DepthLoopGains()
        self.smc = smc or SMCGains()
        self._state: _State | None = None

    # ------------------------------------------------------------------ state
    def reset(self, shape: tuple[int, ...]) -> None:
        """Zero the reference filter (theta_d = theta_dot_d = 0) for a batch ``shape``.

        Zero matches the empty message channel at the first step, so neighbours
        and the vehicle agree on theta_d from the start.
        """
        self._state = _State(np.zeros(shape), np.zeros(shape), self._initial_extra(shape))

    def _initial_extra(self, shape: tuple[int, ...]) -> dict[str, np.ndarray]:
        return {}

    @property
    def state(self) -> _State:
        if self._state is None:
            raise RuntimeError("call reset(shape) before compute()")
        return self._state

    def message(self) -> np.ndarray:
        """The message to broadcast: theta_d and its rate (already advanced), (B, N, 2)."""
        return encode_message(self.state.theta_d, self.state.theta_d_rate)

    # ------------------------------------------------------------- the loops
    def _slope(self) -> float | np.ndarray:
        """lambda of (33): a float, or per world (B, 1) for the grouped controller."""
        return self.smc.lam

    def _switch(self, s: np.ndarray) -> np.ndarray:
        phi = self.smc.boundary_layer
        return np.sign(s) if phi == 0 else np.clip(s / phi, -1.0, 1.0)

    def loop_terms(self, own: OwnMeasurements, inbox: Inbox) -> dict[str, np.ndarray]:
        """Both loops' signals of this step, by symbol (``s`` the surface (33), ...).

        Reads the controller state without advancing it; :meth:`compute` advances it.
        The centralised adaptation signal needs every vehicle's surface ``s`` first.
        """
        st, g = self.state, self.depth
        # Outer loop. (15)-(16): z_tilde_i = z_i - sum_j a_ij z_j, leader z_0 = z_d.
        z_ref, z_ref_rate = coordinated_depth_reference(inbox)
        z_tilde = own.z - z_ref
        # (23)-(25): commanded depth rate with the saturation Phi_z, then (24) with
        # alpha = atan2(w, u) (sign for NED, see module doc) and the guard.
        rate_cmd = z_ref_rate - g.lambda_z * g.phi_z * np.clip(z_tilde / g.phi_z, -1.0, 1.0)
        theta_f, _ = pitch_command(rate_cmd, own.u, own.w, g.max_path_angle)
        # (26): theta_d_ddot = w^2 (theta_f - theta_d) - 2 w theta_d_dot.
        om = g.omega_theta
        theta_d_acc = om * om * (theta_f - st.theta_d) - 2.0 * om * st.theta_d_rate

        # Inner loop. eps = theta - theta_d; neighbours' eps from their messages.
        lam = self._slope()
        eps = own.theta - st.theta_d
        eps_rate = own.q - st.theta_d_rate
        nb_theta_d, nb_theta_d_rate = decode_message(inbox.message)
        nb_eps = inbox.pitch - nb_theta_d
        nb_eps_rate = inbox.pitch_rate - nb_theta_d_rate
        # (27)/(30)/(31): e = L (theta - theta_d), leader's eps_0 = 0.
        e = eps - inbox.neighbour_sum(nb_eps)
        e_rate = eps_rate - inbox.neighbour_sum(nb_eps_rate)
        s = e_rate + lam * e  # (33)
        y = np.stack(
            [own.u * own.w, own.q, own.q * np.abs(own.q), np.sin(own.theta), np.cos(own.theta)],
            axis=-1,
        )  # regressor Y of (32)
        return {
            "z_tilde": z_tilde, "theta_f": theta_f, "theta_d_acc": theta_d_acc,
            "e": e, "e_rate": e_rate, "s": s, "xi": eps_rate + lam * eps, "y": y,
        }

    def _advance_filter(self, theta_d_acc: np.ndarray, dt: float) -> None:
        # The reference filter is advanced with its own exact step under a held
        # theta_f (its input is sampled at the control instant, like the rudder).
        st, om = self.state, self.depth.omega_theta
        theta_f = st.theta_d + (theta_d_acc + 2.0 * om * st.theta_d_rate) / (om * om)
        st.theta_d, st.theta_d_rate = critically_damped_step(
            st.theta_d, st.theta_d_rate, theta_f, om, dt
        )

    def _reach(self, s: np.ndarray, n_gain: np.ndarray | float) -> np.ndarray:
        """Reaching law (36) plus the robust term of (37): -T s - (K + N) sw(s)."""
        return -self.smc.t * s - (self.smc.k + n_gain) * self._switch(s)

    def compute(
        self,
        own: OwnMeasurements,
        inbox: Inbox,
        dt: float,
        *,
        sigma: np.ndarray | None = None,
    ) -> ControlTerms:
        """Rudder command for this step; advances the controller state by ``dt`` [s].

        ``sigma`` is only used by the adaptive controller's centralised variant.
        """
        tr = self.loop_terms(own, inbox)
        # (37): delta = c [ -T s - K sgn s - a Y - N sgn s + theta_d_ddot - Lambda L q ].
        x_bracket = (
            self._reach(tr["s"], self.smc.n)
            - tr["y"] @ self.model.a
            + tr["theta_d_acc"]
            - self.smc.lam * tr["e_rate"]
        )
        rudder = x_bracket / self.model.b  # c = 1/b < 0
        terms = self._log(tr, rudder)
        self._advance_filter(tr["theta_d_acc"], dt)
        return terms

    def _log(self, tr: dict[str, np.ndarray], rudder: np.ndarray) -> ControlTerms:
        return ControlTerms(
            rudder=rudder, depth_error=tr["z_tilde"], theta_f=tr["theta_f"],
            theta_d=self.state.theta_d.copy(), pitch_error=tr["e"], surface=tr["s"],
            xi=tr["xi"],
        )


class AdaptiveSlidingModeController(SlidingModeController):
    """Coordinated depth adaptive SMC, eqs. (64)-(65), for a batch of vehicles.

    Estimates a_hat (initialised from the nominal ``model``), c_hat (from 1/b)
    and N_hat (from ``smc.n``) online; see the module docstring for the sign
    correction, the adaptation signal and the projection.
    """

    def __init__(
        self,
        model: PitchModel,
        *,
        depth: DepthLoopGains | None = None,
        smc: SMCGains | None = None,
        adaptation: AdaptationGains | None = None,
    ) -> None:
        super().__init__(model, depth=depth, smc=smc)
        self.adaptation = adaptation or AdaptationGains()

    def _initial_extra(self, shape: tuple[int, ...]) -> dict[str, np.ndarray]:
        return {
            "a_hat": np.broadcast_to(self.model.a, shape + (5,)).copy(),
            "c_hat": np.full(shape, 1.0 / self.model.b),
            "n_hat": np.full(shape, float(self.smc.n)),
        }

    @property
    def estimates(self) -> dict[str, np.ndarray]:
        """Current a_hat (B, N, 5), c_hat (B, N), N_hat (B, N)."""
        return {k: v.copy() for k, v in self.state.extra.items()}

    def compute(
        self,
        own: OwnMeasurements,
        inbox: Inbox,
        dt: float,
        *,
        sigma: np.ndarray | None = None,
    ) -> ControlTerms:
        ad, ex = self.adaptation, self.state.extra
        tr = self.loop_terms(own, inbox)
        s = tr["s"]
        # (64): X = -T s - K sgn s - a_hat Y - N_hat sgn s + theta_d_ddot - Lambda L q.
        x_bracket = (
            self._reach(s, ex["n_hat"])
            - np.einsum("...j,...j->...", tr["y"], ex["a_hat"])
            + tr["theta_d_acc"]
            - self.smc.lam * tr["e_rate"]
        )
        rudder = ex["c_hat"] * x_bracket
        terms = self._log(tr, rudder)

        # (65), sign-corrected.  sigma: the proof's term is (L^-T S)_i ("centralised");
        # the default "xi" = (L^-1 S)_i is the distributed stand-in (module docstring).
        if ad.adaptation_signal == "xi":
            sig = tr["xi"]
        elif ad.adaptation_signal == "surface":
            sig = s
        else:
            if sigma is None:
                raise ValueError(
                    "sigma: the 'centralised' adaptation needs sigma = (L^-T S)_i from the "
                    "fleet simulator (paper_adaptation_signal); a single vehicle cannot "
                    "compute it"
                )
            sig = sigma
        active = np.abs(s) >= ad.adaptation_deadzone
        if math.isfinite(ad.anti_windup_limit):
            # conditional integration: no adaptation while the command saturates
            active &= np.abs(rudder) <= ad.anti_windup_limit
        sig = sig * active.astype(float)
        c_nom = 1.0 / self.model.b
        ex["a_hat"] = ex["a_hat"] + dt * np.asarray(ad.k1) * sig[..., None] * tr["y"]
        c_new = ex["c_hat"] - dt * ad.k2 * math.copysign(1.0, self.model.b) * sig * x_bracket
        lo, hi = sorted((ad.c_bounds[0] * c_nom, ad.c_bounds[1] * c_nom))
        ex["c_hat"] = np.clip(c_new, lo, hi)  # projection (documented)
        ex["n_hat"] = np.clip(ex["n_hat"] + dt * ad.k3 * sig * self._switch(s), 0.0, ad.n_max)
        self._advance_filter(tr["theta_d_acc"], dt)
        return terms


class GroupedSlidingModeController(SlidingModeController):
    """Several worlds' SMC / adaptive SMC controllers as one batched controller.

    ``controllers[b]`` (a :class:`SlidingModeController` or an
    :class:`AdaptiveSlidingModeController`, each with its own frozen gains) controls world
    ``b`` of the batch ``(B, N)``, ``B = len(controllers)``: the result of world ``b`` is
    that controller's, operation for operation (the per-world gains are arrays of shape
    (B, 1) broadcast over the vehicles, the scalar ones computed as the single controller
    computes them), while the step is one pass of numpy calls for all worlds instead of
    one pass per world (the calls on tiny arrays cost their overhead, not their size).

    All worlds share the nominal ``model`` and the :class:`DepthLoopGains` (else
    ``ValueError``); :class:`SMCGains` and :class:`AdaptationGains` (adaptive worlds)
    may differ per world.  ``compute(..., sigma=)``: the proof's signal ``(L^-T S)_i``,
    (B, N) or a function of the surfaces giving it, read in the worlds whose adaptation
    signal is ``"centralised"`` only.  (The base class's ``smc`` is unused: the gains are
    the ``controllers``'.)  ``backend``: ``"auto"`` (default) computes the step with the
    numba kernels of :mod:`.compiled` where numba is installed, ``"numba"`` insists on
    them, ``"numpy"`` runs the code here (the reference; the two agree to ~1e-13 and
    differ only in rounding order).
    """

    def __init__(self, controllers: Sequence[SlidingModeController], *,
                 backend: str = "auto") -> None:
        if backend not in ("auto", "numba", "numpy"):
            raise ValueError(f"backend: expected 'auto', 'numba' or 'numpy', got {backend!r}")
        from . import compiled

        if backend == "numba" and not compiled.COMPILED_AVAILABLE:
            raise ImportError("backend='numba' needs numba (the 'fast' extra)")
        #: whether :meth:`compute` runs the compiled step (:mod:`.compiled`), the same
        #: numbers as the numpy one here (``tests/test_control.py``)
        self.compiled = backend != "numpy" and compiled.COMPILED_AVAILABLE
        ctrls = list(controllers)
        if not ctrls:
            raise ValueError("controllers: need at least one")
        for c in ctrls:
            if not isinstance(c, SlidingModeController) or isinstance(
                    c, GroupedSlidingModeController):
                raise TypeError(f"controllers: expected SlidingModeController instances, "
                                f"got {type(c).__name__}")
        first = ctrls[0]
        if any(c.model != first.model or c.depth != first.depth for c in ctrls):
            raise ValueError("controllers: the worlds must share the nominal model and the "
                             "depth-loop gains (only SMCGains / AdaptationGains may differ)")
        super().__init__(first.model, depth=first.depth)
        self.controllers = ctrls

        def col(values: Sequence[float]) -> np.ndarray:
            return np.array(values, dtype=float).reshape(-1, 1)

        gains = [c.smc for c in ctrls]
        self._lam = col([g.lam for g in gains])
        self._t = col([g.t for g in gains])
        self._k = col([g.k for g in gains])
        self._n = col([g.n for g in gains])
        phi = [g.boundary_layer for g in gains]
        self._sgn = col([p == 0 for p in phi]) > 0.5  # worlds with the paper's sgn
        self._phi = col([p if p != 0 else 1.0 for p in phi])
        adaptive = [isinstance(c, AdaptiveSlidingModeController) for c in ctrls]
        self._adaptive = col(adaptive) > 0.5
        ad = [c.adaptation if isinstance(c, AdaptiveSlidingModeController)
              else AdaptationGains() for c in ctrls]  # fixed-gain worlds: unused
        self._k1 = np.array([a.k1 for a in ad], dtype=float).reshape(-1, 1, 5)
        self._k2 = col([a.k2 for a in ad])
        self._k3 = col([a.k3 for a in ad])
        self._n_max = col([a.n_max for a in ad])
        self._deadzone = col([a.adaptation_deadzone for a in ad])
        self._windup = col([a.anti_windup_limit for a in ad])
        self._windup_on = col([math.isfinite(a.anti_windup_limit) for a in ad]) > 0.5
        signal = [a.adaptation_signal for a in ad]
        self._use_xi = col([s == "xi" for s in signal]) > 0.5
        self._use_surface = col([s == "surface" for s in signal]) > 0.5
        self.centralised = np.array([a and s == "centralised"
                                     for a, s in zip(adaptive, signal)])
        c_nom = 1.0 / self.model.b
        bounds = [sorted((a.c_bounds[0] * c_nom, a.c_bounds[1] * c_nom)) for a in ad]
        self._c_lo, self._c_hi = col([b[0] for b in bounds]), col([b[1] for b in bounds])
        # the same per-world values as one matrix, for the compiled step
        self._wpar = np.ascontiguousarray(np.concatenate(
            [self._lam, self._t, self._k, self._n, self._sgn, self._phi, self._adaptive,
             self._k2, self._k3, self._n_max, self._deadzone, self._windup,
             self._windup_on, self._use_xi, self._use_surface, self._c_lo, self._c_hi,
             self._k1[:, 0, :]], axis=1).astype(float))
        assert self._wpar.shape[1] == len(compiled.W_PARAMS)  # the kernel's column order
        self._any_centralised = bool(self.centralised.any())
        self._model_a = np.asarray(self.model.a, dtype=float)
        self._loop_gains = np.array([self.depth.lambda_z, self.depth.phi_z,
                                     self.depth.omega_theta,
                                     math.sin(self.depth.max_path_angle)])

    @property
    def n_worlds(self) -> int:
        return len(self.controllers)

    def reset(self, shape: tuple[int, ...]) -> None:
        if len(shape) != 2 or shape[0] != self.n_worlds:
            raise ValueError(f"shape: expected ({self.n_worlds}, N) (one world per "
                             f"controller), got {shape}")
        super().reset(shape)

    def _initial_extra(self, shape: tuple[int, ...]) -> dict[str, np.ndarray]:
        # as AdaptiveSlidingModeController's (rows of fixed-gain worlds unused)
        return {
            "a_hat": np.broadcast_to(self.model.a, shape + (5,)).copy(),
            "c_hat": np.full(shape, 1.0 / self.model.b),
            "n_hat": np.broadcast_to(self._n, shape).copy(),
        }

    def _slope(self) -> np.ndarray:
        return self._lam

    def _switch(self, s: np.ndarray) -> np.ndarray:
        # sgn(s) or sat(s / phi), per world
        return np.where(self._sgn, np.sign(s), np.clip(s / self._phi, -1.0, 1.0))

    def compute(
        self,
        own: OwnMeasurements,
        inbox: Inbox,
        dt: float,
        *,
        sigma: np.ndarray | Callable[[np.ndarray], np.ndarray] | None = None,
    ) -> ControlTerms:
        """Each world's :meth:`SlidingModeController.compute` /
        :meth:`AdaptiveSlidingModeController.compute`, in one pass.

        ``sigma`` may also be a function of this step's surfaces ``s`` (B, N) (then the
        loop terms are computed once, not once for sigma and once here)."""
        if self.compiled and inbox.message.shape[-1] >= MESSAGE_DIM:
            return self._compute_compiled(own, inbox, dt, sigma)
        ex = self.state.extra
        tr = self.loop_terms(own, inbox)
        if callable(sigma):
            sigma = sigma(tr["s"])
        s = tr["s"]
        sw = self._switch(s)
        adaptive, fixed = bool(self._adaptive.any()), not bool(self._adaptive.all())
        tail = tr["theta_d_acc"]
        rudder = np.zeros_like(s)
        if fixed:  # (37) with the fixed gains
            x_fixed = (
                (-self._t * s - (self._k + self._n) * sw)
                - tr["y"] @ self.model.a
                + tail
                - self._lam * tr["e_rate"]
            )
            rudder = x_fixed / self.model.b
        if adaptive:  # (64)
            x_bracket = (
                (-self._t * s - (self._k + ex["n_hat"]) * sw)
                - np.einsum("...j,...j->...", tr["y"], ex["a_hat"])
                + tail
                - self._lam * tr["e_rate"]
            )
            rudder = np.where(self._adaptive, ex["c_hat"] * x_bracket, rudder)
        terms = self._log(tr, rudder)
        if adaptive:  # (65), sign-corrected, per world (AdaptiveSlidingModeController)
            if self.centralised.any():
                if sigma is None:
                    raise ValueError("sigma: a world with the 'centralised' adaptation "
                                     "needs sigma = (L^-T S)_i (paper_adaptation_signal)")
                other = sigma
            else:
                other = s
            sig = np.where(self._use_xi, tr["xi"], np.where(self._use_surface, s, other))
            active = np.abs(s) >= self._deadzone
            active &= ~self._windup_on | (np.abs(rudder) <= self._windup)
            active &= self._adaptive
            sig = sig * active.astype(float)
            a_new = ex["a_hat"] + dt * self._k1 * sig[..., None] * tr["y"]
            c_new = ex["c_hat"] - dt * self._k2 * math.copysign(1.0, self.model.b) \
                * sig * x_bracket
            n_new = np.clip(ex["n_hat"] + dt * self._k3 * sig * sw, 0.0, self._n_max)
            keep = ~self._adaptive  # fixed-gain worlds: their estimates are not used
            ex["a_hat"] = np.where(keep[..., None], ex["a_hat"], a_new)
            ex["c_hat"] = np.where(keep, ex["c_hat"], np.clip(c_new, self._c_lo, self._c_hi))
            ex["n_hat"] = np.where(keep, ex["n_hat"], n_new)
        self._advance_filter(tr["theta_d_acc"], dt)
        return terms

    def _compute_compiled(
        self, own: OwnMeasurements, inbox: Inbox, dt: float,
        sigma: np.ndarray | Callable[[np.ndarray], np.ndarray] | None,
    ) -> ControlTerms:
        """:meth:`compute` by the kernels of :mod:`.compiled` (state updated in place)."""
        from . import compiled as C

        st, ex = self.state, self.state.extra
        shape = st.theta_d.shape
        terms = np.empty((len(C.LOOP_TERMS),) + shape)
        y = np.empty(shape + (5,))
        f = np.asarray
        C.loop_terms(f(own.u, float), f(own.w, float), f(own.q, float), f(own.z, float),
                     f(own.theta, float), f(inbox.leader_weight, float),
                     f(inbox.leader_depth, float), f(inbox.leader_depth_rate, float),
                     f(inbox.weight, float), f(inbox.depth, float),
                     f(inbox.depth_rate, float), f(inbox.pitch, float),
                     f(inbox.pitch_rate, float), f(inbox.message, float), st.theta_d,
                     st.theta_d_rate, self._lam[:, 0], self._loop_gains, MESSAGE_SCALE,
                     terms, y)
        s = terms[C.LOOP_TERMS.index("s")]
        if callable(sigma):
            sigma = sigma(s)
        if sigma is None:
            if self._any_centralised:
                raise ValueError("sigma: a world with the 'centralised' adaptation "
                                 "needs sigma = (L^-T S)_i (paper_adaptation_signal)")
            sig = s  # read by no world
        else:
            sig = np.asarray(sigma, dtype=float)
            if sig.shape != shape:
                sig = np.broadcast_to(sig, shape)
        theta_d = st.theta_d.copy()  # the logged reference, before the filter step
        rudder = np.empty(shape)
        C.grouped_law(terms, y, sig, self._wpar, self._model_a,
                      float(self.model.b), float(self.depth.omega_theta), float(dt),
                      st.theta_d, st.theta_d_rate, ex["a_hat"], ex["c_hat"], ex["n_hat"],
                      rudder)
        row = dict(zip(C.LOOP_TERMS, terms))
        return ControlTerms(rudder=rudder, depth_error=row["z_tilde"],
                            theta_f=row["theta_f"], theta_d=theta_d,
                            pitch_error=row["e"], surface=row["s"], xi=row["xi"])


def paper_adaptation_signal(s: np.ndarray, follower_laplacian: np.ndarray) -> np.ndarray:
    """The proof's adaptation signal ``(L^{-T} S)_i`` of (65)-(72), shape of ``s``.

    ``s`` (..., N): every vehicle's surface (33); ``follower_laplacian`` (N, N): the
    normalised Laplacian's follower block ``L`` (``graph.normalized_laplacian[1:, 1:]``).
    ``S^T L^{-1} y_j = sum_i (L^{-T} S)_i y_ji``: vehicle i's entry is a column of
    ``L^{-1}``, i.e. it depends on the vehicles downstream of i (not distributed).
    """
    s = np.asarray(s, dtype=float)
    n = s.shape[-1]
    # one right-hand side per fleet: the columns of (N, fleets)
    sol = np.linalg.solve(np.asarray(follower_laplacian).T, s.reshape(-1, n).T)
    return sol.T.reshape(s.shape)


def critically_damped_step(
    x: np.ndarray, v: np.ndarray, target: np.ndarray, om: float | np.ndarray, dt: float
) -> tuple[np.ndarray, np.ndarray]:
    """Exact step of x'' = om^2 (target - x) - 2 om x' with target held for dt: the
    reference filter (26).  ``om`` a scalar or an array broadcast with ``x`` (one
    bandwidth per vehicle or per filter)."""
    ex = math.exp(-om * dt) if np.ndim(om) == 0 else np.exp(-np.asarray(om) * dt)
    d = x - target
    # d(t) = (d0 + (v0 + om d0) t) e^{-om t}
    c1 = v + om * d
    d_new = (d + c1 * dt) * ex
    v_new = (c1 - om * (d + c1 * dt)) * ex
    return target + d_new, v_new
