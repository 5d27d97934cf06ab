"""The one parser of the actions the shells receive (pure numpy; no env API).

Every shell (the PettingZoo parallel and AEC envs, both Gymnasium envs, the vector
env) turns what the user passed into the float64 array :meth:`FleetCore.step
<auv_coord_env.envs.core.FleetCore.step>` takes through these functions, so they all
accept and refuse the same values with the same messages:

* real numbers only (Python or numpy ints and floats, arrays of them): a string
  (``"0.5"``), a bool, a complex number or ``None`` raises ``ValueError``; numpy's own
  conversion would parse ``"0.5"`` and drop an imaginary part;
* the exact shape, else ``ValueError``;
* finite values, else ``ValueError`` (the shells check this in the core, where it is free on
  the compiled path; :func:`agent_action` checks it itself for the AEC buffer);
* the parallel env takes a dict ``{agent: action}`` with every agent and no other key;
  anything else (``None``, a list, an array, a float) raises ``ValueError``.

Every bad action raises ``ValueError`` (``docs/environments.md``), whatever is wrong
with it: one type for the caller to catch.

Every message names the agent (``action of agent 'auv_2': ...``) or, for the
single-agent and vector envs, ``action`` / ``actions``.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["agent_action", "agent_actions", "array_action", "is_real_array"]

_REAL_KINDS = ("f", "i", "u")  # numpy dtype kinds of real numbers (bool excluded)


def is_real_array(a: np.ndarray) -> bool:
    """True when ``a`` holds real numbers (float or integer dtype; not bool, str, complex,
    object)."""
    return a.dtype.kind in _REAL_KINDS


def array_action(name: str, value: object, shape: tuple[int, ...], *,
                 check_finite: bool = False) -> np.ndarray:
    """``value`` as a float64 array of ``shape``; errors start with ``name``.

    Parameters
    ----------
    name
        What the messages call the value (``"action"``, ``"action of agent 'auv_1'"``).
    value
        A real number, a sequence of them or an array (float or integer dtype).
    shape
        The required shape.
    check_finite
        Also refuse NaN and infinities (``ValueError``).

    Raises
    ------
    ValueError
        ``value`` is not made of real numbers (strings, bools, complex, None, ragged),
        has the wrong shape, or (``check_finite``) a non-finite value.
    """
    if isinstance(value, np.ndarray):
        a = value
    else:
        if value is None or isinstance(value, (str, bytes, Mapping)):
            raise ValueError(f"{name}: expected an array of real numbers of shape {shape}, got "
                            f"{value!r}")
        try:
            a = np.asarray(value)
        except (TypeError, ValueError) as exc:  # ragged nesting
            raise ValueError(f"{name}: expected an array of real numbers of shape {shape}, "
                            f"got {value!r} ({exc})") from None
    if not is_real_array(a):
        raise ValueError(f"{name}: expected real numbers (int or float), got dtype {a.dtype}: "
                        f"{value!r}")
    if a.shape != shape:
        raise ValueError(f"{name}: expected shape {shape}, got {a.shape}")
    a = a.astype(np.float64, copy=False)
    if check_finite and not np.isfinite(a).all():
        raise ValueError(f"{name}: must be finite, got {value!r}")
    return a


def agent_action(agent: str, value: object, shape: tuple[int, ...], *,
                 check_finite: bool = False) -> np.ndarray:
    """One agent's action: :func:`array_action` with messages naming ``agent``."""
    return array_action(f"action of agent {agent!r}", value, shape, check_finite=check_finite)


def agent_actions(actions: object, agents: Sequence[str], act_dim: int) -> np.ndarray:
    """A dict ``{agent: action}`` as one (N, act_dim) float64 array in the order of
    ``agents``.

    Finiteness is not checked here (the core does it, see the module docstring).

    Raises
    ------
    ValueError
        ``actions`` is not a dict, a missing or unknown agent, or an action that is not
        made of real numbers or has the wrong shape.
    """
    if not isinstance(actions, Mapping):
        raise ValueError(f"actions: expected a dict {{agent: action}} over the agents "
                        f"{list(agents)}, got {type(actions).__name__}: {actions!r}")
    n = len(agents)
    shape = (n, act_dim)
    # fast path: every action an array of real numbers, one conversion of all; anything
    # else takes the checks below (which name the agent).  Not np.array of the mixed
    # values: a bool or str row among float rows would be cast with them.
    if len(actions) == n:
        try:
            values: list[Any] = [actions[a] for a in agents]
        except KeyError:
            values = []
        if values and all(type(v) is np.ndarray and v.dtype.kind in _REAL_KINDS
                          for v in values):
            try:
                buf = np.array(values, dtype=np.float64)
            except ValueError:  # ragged
                buf = None
            if buf is not None and buf.shape == shape:
                return buf
    out = np.empty(shape)
    for i, agent in enumerate(agents):
        if agent not in actions:
            raise ValueError(f"actions: missing the action of agent {agent!r}")
        out[i] = agent_action(agent, actions[agent], (act_dim,))
    if len(actions) != n:
        unknown = sorted(set(actions) - set(agents), key=str)
        raise ValueError(f"actions: unknown agent(s) {unknown}; agents: {list(agents)}")
    return out
