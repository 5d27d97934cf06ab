"""Checks of user input shared by the parsers (pure Python; the bottom layer).

Every message names the key and says what is allowed: ``"max_depth: must be a finite
number > 0 m, got -1"``.  The parsers of each type live beside the type (``from_spec``
class methods); these are the pieces they share.
"""

from __future__ import annotations

import math
import re
from collections.abc import Mapping, Sequence
from typing import Any

import numpy as np

__all__ = ["check_keys", "check_seed", "finite", "integer", "prefixed", "real"]


def real(name: str, value: object) -> float:
    """``value`` as a float; ``TypeError`` for anything but a real number (bools included)."""
    if isinstance(value, bool) or not isinstance(value, (int, float, np.integer, np.floating)):
        raise TypeError(f"{name}: expected a real number, got {value!r}")
    return float(value)


def finite(name: str, value: object, *, low: float = -math.inf, low_open: bool = False,
           high: float = math.inf, unit: str = "") -> float:
    """``value`` as a finite float in ``[low, high]`` (``(low, high]`` with ``low_open``)."""
    v = real(name, value)
    if math.isfinite(v) and (v > low if low_open else v >= low) and v <= high:
        return v
    if math.isfinite(high):
        allowed = f"in {'(' if low_open else '['}{low:g}, {high:g}]"
    else:
        allowed = f"{'>' if low_open else '>='} {low:g}"
    unit = f" {unit}" if unit else ""
    raise ValueError(f"{name}: must be a finite number {allowed}{unit}, got {value!r}")


def integer(name: str, value: object, *, low: int, high: int | None = None) -> int:
    """``value`` as an int in ``[low, high]``; ``TypeError`` for bools and non-integers."""
    if isinstance(value, bool) or not isinstance(value, (int, np.integer)):
        bound = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise TypeError(f"{name}: expected an integer {bound}, got {value!r}")
    if value < low or (high is not None and value > high):
        bound = f">= {low}" if high is None else f"in [{low}, {high}]"
        raise ValueError(f"{name}: must be an integer {bound}, got {value!r}")
    return int(value)


def check_seed(seed: object, name: str = "seed") -> int | None:
    """A ``reset(seed=...)`` seed: None or an int >= 0 (what ``np.random.default_rng`` and
    Gymnasium take); ``TypeError`` for bools, floats, strings, ``ValueError`` for a
    negative int - not numpy's own ``SeedSequence`` errors."""
    if seed is None:
        return None
    if isinstance(seed, bool) or not isinstance(seed, (int, np.integer)):
        raise TypeError(f"{name}: expected None or an integer >= 0, got {seed!r}")
    if seed < 0:
        raise ValueError(f"{name}: must be None or an integer >= 0, got {seed!r}")
    return int(seed)


def check_keys(name: str, spec: object, allowed: Sequence[str]) -> Mapping[str, Any]:
    """``spec`` as a mapping whose keys are all in ``allowed``; ``TypeError`` otherwise."""
    if not isinstance(spec, Mapping):
        raise TypeError(f"{name}: expected a dict with keys {list(allowed)}, got {spec!r}")
    unknown = sorted(str(k) for k in set(spec) - set(allowed))
    if unknown:
        raise TypeError(f"{name}: unknown key(s) {unknown}; allowed: {list(allowed)}")
    return spec


def prefixed(exc: Exception, prefix: str) -> Exception:
    """``exc`` as the same type with ``prefix`` in front (``"x: ..."`` becomes
    ``"prefix.x: ..."``)."""
    msg = str(exc)
    if re.match(r"^[\w\[\]'.]+:", msg):
        return type(exc)(f"{prefix}.{msg}")
    return type(exc)(f"{prefix}: {msg}")
