"""Scripted baseline policies for the auv-coord environments (``docs/baselines.md``).

``SMCPolicy`` and ``ASMCPolicy`` are the paper's controllers, ``PIDPolicy`` a tuned
cascaded PID; all map observations to actions with a separate controller per agent.
``make_policy(name, env_or_layout, **kw)`` builds one by name (for the benchmark CLI).
"""

from __future__ import annotations

from typing import Any

from auv_coord_env.envs.task import ObservationLayout

from .pid import PIDPolicy
from .scripted import (
    TUNED_VEHICLES,
    ASMCPolicy,
    EnvelopeWarning,
    ScriptedPolicy,
    SMCPolicy,
    env_knowledge,
)

__all__ = ["POLICIES", "POLICY_NAMES", "TUNED_VEHICLES", "ASMCPolicy", "EnvelopeWarning",
           "PIDPolicy", "SMCPolicy", "ScriptedPolicy", "env_knowledge", "make_policy"]

#: Policy classes by name.
POLICIES: dict[str, type[ScriptedPolicy]] = {
    "smc": SMCPolicy,
    "asmc": ASMCPolicy,
    "pid": PIDPolicy,
}


#: Every name :func:`make_policy` takes: the classes, and the sliding-mode ones with the
#: boundary layer ``phi = k dt`` (``"-bl"``; ``docs/reproduction.md``).
POLICY_NAMES: tuple[str, ...] = ("smc", "asmc", "smc-bl", "asmc-bl", "pid")


def make_policy(name: str, env_or_layout: Any, **kw: Any) -> ScriptedPolicy:
    """The policy ``name`` (one of :data:`POLICY_NAMES`) for an env or a layout.

    ``"smc-bl"`` / ``"asmc-bl"``: the SMC / adaptive SMC with the boundary layer
    ``phi = k dt``, the narrowest whose one-step switching term does not overshoot
    (a ``smc=`` gains keyword overrides it).

    With an env, ``kw`` are the keywords of ``from_env`` (``model=`` and the gains; see
    :func:`env_knowledge` for what is read from the env).  With an
    :class:`ObservationLayout`, ``kw`` must hold the constructor's ``model``, ``dt`` and
    ``rudder_limit`` (and optionally the gains).  Unknown keywords raise ``TypeError``.
    """
    if name not in POLICY_NAMES:
        raise ValueError(f"name: unknown policy {name!r}; allowed: {list(POLICY_NAMES)}")
    cls = POLICIES[name.removesuffix("-bl")]
    if name.endswith("-bl") and "smc" not in kw:
        from auv_coord_env.control.smc import SMCGains

        dt = kw["dt"] if isinstance(env_or_layout, ObservationLayout) \
            else env_knowledge(env_or_layout)["dt"]
        kw["smc"] = SMCGains(boundary_layer=SMCGains().k * dt)
    if isinstance(env_or_layout, ObservationLayout):
        return cls(layout=env_or_layout, **kw)
    return cls.from_env(env_or_layout, **kw)
