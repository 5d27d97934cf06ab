"""The ``infos`` of the shells, built from a :class:`~.results.StepResult`.

:func:`agent_infos`: one dict per agent (PettingZoo, ``DepthControl``);
:func:`fleet_info`: one dict per world or batched (``FleetDepthControl`` and the
vector env).  Nothing here imports gymnasium or pettingzoo.

Two forms (``EnvConfig.rich_infos``):

* flat (default; the v1 ids): every value a number, a bool or a numeric array, so that
  TorchRL, BenchMARL and other tensor libraries can stack them.  The reward terms are
  ``reward_depth``, ``reward_pitch``, ``reward_effort``, ``reward_termination``
  (:data:`~.task.REWARD_TERMS`) and the reason an episode ended is ``termination_code``,
  an int of :data:`TERMINATION_CODES` (0: not terminated).
* rich (``rich_infos=True``; the v0 ids): the reward terms nested in ``reward_terms`` and
  ``termination_reason`` None or a name, as before.
"""

from __future__ import annotations

from typing import Any

import numpy as np

from .results import StepResult
from .task import BASE_REWARD_TERMS, REWARD_TERMS, ROW_TERM_DEPTH, TERMINATION_REASONS

__all__ = ["TERMINATION_CODES", "agent_infos", "fleet_info"]

#: ``termination_code`` of the flat infos -> the reason's name (``termination_reason`` of
#: the rich infos; None for 0, not terminated).  Codes grow with priority
#: (:class:`~.task.Termination`).
TERMINATION_CODES: dict[int, str | None] = dict(enumerate(TERMINATION_REASONS))

# The per-agent floats of one world, in the order agent_infos reads them: the reward
# terms then z_tilde and the pitch error (the table's rows from the first term on).
_INFO_ROWS = slice(ROW_TERM_DEPTH, None)
assert len(REWARD_TERMS) == 6  # the dict literal below names them


def agent_infos(res: StepResult, world: int = 0, rich: bool = False,
                extra_terms: bool = False) -> list[dict]:
    """Per-agent info dicts of world ``world`` (what the single-world shells return).

    Keys: ``t`` [s], ``z_tilde`` [m], ``pitch_error`` [rad], the signed weighted reward
    terms (see :data:`~.task.REWARD_TERMS`; zeros after a reset) and the termination:
    flat (default) ``reward_depth`` ... ``reward_termination`` and ``termination_code``
    (an int of :data:`TERMINATION_CODES`); ``rich``: ``reward_terms`` (a dict) and
    ``termination_reason`` (None or a name of :data:`~.task.TERMINATION_REASONS`).  With
    communication faults configured also ``disconnected`` (no path from v0 over the
    working links) and ``isolated`` (no usable input: the vehicle holds its last inbox,
    see :mod:`auv_coord_env.faults.network`), both bool.  ``extra_terms``: also the
    ``team_depth`` and ``rudder_rate`` terms (the shells set it when either weight is
    non-zero, so the default infos stay those of the four classic terms).
    """
    t = float(res.clock.item(0, world))
    code = res.reason.item(world)
    sub = res.table[_INFO_ROWS, world]
    # few agents: one list per agent is cheapest; many: one list per quantity (N lists
    # per step made the cyclic GC run often enough to cost ~30 % at N = 1,000)
    rows: Any = sub.T.tolist() if sub.shape[1] < 64 else zip(*sub.tolist())
    # dict literals: the cheapest way to build N small dicts (key order: REWARD_TERMS')
    infos: list[dict[str, Any]]
    if rich:
        reason = TERMINATION_REASONS[code]
        infos = [
            {
                "t": t,
                "z_tilde": zt,
                "pitch_error": pe,
                "reward_terms": {"depth": d, "pitch": p, "effort": e, "termination": f},
                "termination_reason": reason,
            }
            for d, p, e, f, _, _, zt, pe in rows
        ]
    else:
        infos = [
            {
                "t": t,
                "z_tilde": zt,
                "pitch_error": pe,
                "reward_depth": d,
                "reward_pitch": p,
                "reward_effort": e,
                "reward_termination": f,
                "termination_code": code,
            }
            for d, p, e, f, _, _, zt, pe in rows
        ]
    if extra_terms:  # the table's rows 4 and 5 of the terms: team_depth, rudder_rate
        for info, td, rr in zip(infos, sub[4].tolist(), sub[5].tolist()):
            if rich:
                info["reward_terms"].update(team_depth=td, rudder_rate=rr)
            else:
                info["reward_team_depth"], info["reward_rudder_rate"] = td, rr
    if res.disconnected is not None and res.isolated is not None:
        disc, iso = res.disconnected[world].tolist(), res.isolated[world].tolist()
        for i, info in enumerate(infos):
            info["disconnected"] = disc[i]
            info["isolated"] = iso[i]
    return infos


_REASON_NAMES = np.array(TERMINATION_REASONS, dtype=object)


def _same(a: np.ndarray) -> np.ndarray:
    return a


def fleet_info(res: StepResult, world: int | None = None, *, copy: bool = True,
               rich: bool = False, extra_terms: bool = False) -> dict[str, Any]:
    """Info of the centralised fleet envs.

    ``world`` an int: per-vehicle arrays of shape (N,), ``t`` a float and
    ``termination_code`` an int (flat, default) or ``termination_reason`` None or a
    name (``rich``).  ``world=None`` (the vector env): the same keys batched over
    worlds, (B, N) / (B,) arrays (``termination_reason`` an object array), each
    top-level key with its ``"_key"`` mask (all True), as Gymnasium's vector envs do.
    The reward terms are ``reward_<term>`` arrays (flat) or the ``reward_terms`` dict
    (rich).  With communication faults also ``disconnected`` and ``isolated`` (bool per
    vehicle), as the PettingZoo infos.

    ``copy``: the arrays are copies (default), else views of ``res``'s arrays, which
    every step makes fresh (never the core's state), so an info may hold them.
    """
    w = slice(None) if world is None else world
    c = np.copy if copy else _same
    terms = res.terms
    names = REWARD_TERMS if extra_terms else BASE_REWARD_TERMS  # see agent_infos
    info: dict[str, Any] = {
        "t": float(res.t[w]) if world is not None else c(res.t),
        "z_tilde": c(res.z_tilde[w]),
        "pitch_error": c(res.pitch_error[w]),
    }
    if rich:
        info["reward_terms"] = {k: c(terms[k][w]) for k in names}
    else:
        info.update({f"reward_{k}": c(terms[k][w]) for k in names})
    info["agent_rewards"] = c(res.individual[w])
    if rich:
        info["termination_reason"] = _REASON_NAMES[res.reason[w]]
    else:
        code = res.reason[w]
        info["termination_code"] = int(code) if world is not None \
            else np.asarray(code, dtype=np.int64).copy()
    if res.disconnected is not None and res.isolated is not None:
        info["disconnected"] = res.disconnected[w].copy()
        info["isolated"] = res.isolated[w].copy()
    if world is None:
        ones = np.ones(res.t.shape[0], dtype=bool)
        for key in list(info):
            info[f"_{key}"] = ones.copy()
    return info
