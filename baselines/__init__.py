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

import sys
import warnings
from pathlib import Path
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


def _claims_baselines(info: Path) -> bool:
    """Whether the installed distribution ``info`` (a ``*.dist-info`` / ``*.egg-info``
    folder) ships a top-level ``baselines``: its ``top_level.txt``, else its ``RECORD``."""
    try:
        top = info / "top_level.txt"
        if top.is_file():
            return "baselines" in top.read_text(encoding="utf-8").split()
        record = info / "RECORD"
        if record.is_file():
            with record.open(encoding="utf-8") as fh:
                return any(line.startswith("baselines/") for line in fh)
    except (OSError, UnicodeError):  # an unreadable distribution: nothing to say
        pass
    return False


def _other_owners() -> list[str]:
    """Installed distributions other than auv-coord-env that ship a top-level
    ``baselines`` (their files and these share one folder: one shadows the other).

    What ``importlib.metadata.packages_distributions()`` answers for the name, read
    from the metadata folders on ``sys.path`` directly: that call parses every
    installed distribution's metadata (~0.4 s at import with the rl extras)."""
    owners = set()
    for entry in dict.fromkeys(sys.path):
        try:
            infos = [p for p in Path(entry or ".").iterdir()
                     if p.suffix in (".dist-info", ".egg-info")]
        except OSError:  # a missing folder or a zip file on sys.path
            continue
        for info in infos:
            name = info.name.rsplit(".", 1)[0].split("-", 1)[0]
            norm = name.lower().replace("_", "-")
            if norm != __distribution__ and _claims_baselines(info):
                owners.add(norm)
    return sorted(owners)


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
