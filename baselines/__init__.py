"""Scripted baseline policies for the auv-coord environments (``docs/baselines.md``).

``SMCPolicy`` and ``ASMCPolicy`` are the paper's controllers, ``PIDPolicy`` a tuned
cascaded PID; all map observations to actions with a separate controller per agent.
``make_policy(name, env_or_layout, **kw)`` builds one by name (for the benchmark CLI).
"""

from __future__ import annotations

from typing import Any

from auv_coord_env.envs.core import ObservationLayout

from .pid import PIDPolicy
from .scripted import ASMCPolicy, ScriptedPolicy, SMCPolicy, env_knowledge

__all__ = ["POLICIES", "ASMCPolicy", "PIDPolicy", "SMCPolicy", "ScriptedPolicy",
           "env_knowledge", "make_policy"]

#: Policy classes by name.
POLICIES: dict[str, type[ScriptedPolicy]] = {
    "smc": SMCPolicy,
    "asmc": ASMCPolicy,
    "pid": PIDPolicy,
}


def make_policy(name: str, env_or_layout: Any, **kw: Any) -> ScriptedPolicy:
    """The policy ``name`` (``"smc"``, ``"asmc"`` or ``"pid"``) for an env or a layout.

    With an env, ``kw`` are the keywords of ``from_env`` (``model=`` and the gains; see
    :func:`env_knowledge` for what is read from the env).  With an
    :class:`ObservationLayout`, ``kw`` must hold the constructor's ``model``, ``dt`` and
    ``rudder_limit`` (and optionally the gains).  Unknown keywords raise ``TypeError``.
    """
    try:
        cls = POLICIES[name]
    except (KeyError, TypeError):
        raise ValueError(f"name: unknown policy {name!r}; allowed: {sorted(POLICIES)}") from None
    if isinstance(env_or_layout, ObservationLayout):
        return cls(layout=env_or_layout, **kw)
    return cls.from_env(env_or_layout, **kw)
