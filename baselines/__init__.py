"""Scripted baseline policies for the auv-coord environments (``docs/baselines.md``).

``SMCPolicy`` and ``ASMCPolicy`` are the paper's controllers, ``PIDPolicy`` a tuned
cascaded PID; all map observations to actions with a separate controller per agent.
``make_policy(name, env_or_layout, **kw)`` builds one by name (for the benchmark CLI).

``baselines`` is also another PyPI project's top-level name (OpenAI Baselines): this
package carries ``__distribution__ = "auv-coord-env"`` (``auv_coord_env._baselines.load``
checks it) and warns at import when another installed distribution claims the name too
(``docs/interop.md``).
"""

from __future__ import annotations

import warnings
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

#: The distribution this ``baselines`` belongs to (checked by ``auv_coord_env._baselines``).
__distribution__ = "auv-coord-env"


def _other_owners() -> list[str]:
    """Installed distributions other than auv-coord-env that ship a top-level
    ``baselines`` (their files and these share one folder: one shadows the other)."""
    from importlib import metadata

    try:
        owners = metadata.packages_distributions().get("baselines", [])
    except Exception:  # broken metadata of an unrelated distribution: nothing to say
        return []
    return sorted({o for o in owners if o.lower().replace("_", "-") != __distribution__})


if _other_owners():
    warnings.warn(
        f"the top-level package 'baselines' is also installed by {_other_owners()}; it shares "
        "its folder with auv-coord-env's scripted policies and one shadows the other. Use "
        "separate virtual environments (docs/interop.md, 'The baselines name')",
        RuntimeWarning, stacklevel=2)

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
