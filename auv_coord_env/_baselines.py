"""The project's top-level ``baselines`` package, checked to be this distribution's.

``baselines`` is also the name of another PyPI project (OpenAI Baselines).  Both install a
top-level ``baselines`` folder into site-packages, so one can shadow the other: pip does
not warn when a second distribution writes into the same folder.  :func:`load` imports
``baselines`` and raises a clear ``ImportError`` when the module found is not the one
shipped with this package (no ``__distribution__`` marker, or a folder that is not beside
``auv_coord_env``); ``baselines/__init__.py`` warns when another installed distribution
also claims the name (``docs/interop.md``, "The baselines name").
"""

from __future__ import annotations

import importlib
from pathlib import Path
from types import ModuleType

__all__ = ["DISTRIBUTION", "load"]

#: ``baselines.__distribution__`` of this project's ``baselines``.
DISTRIBUTION = "auv-coord-env"


def load() -> ModuleType:
    """``import baselines``, checked to be auv-coord-env's (see the module docstring)."""
    mod = importlib.import_module("baselines")
    where = getattr(mod, "__file__", None)
    ours = Path(__file__).resolve().parent.parent
    if getattr(mod, "__distribution__", None) != DISTRIBUTION or where is None \
            or Path(where).resolve().parent.parent != ours:
        raise ImportError(
            f"the module 'baselines' found at {where} is not auv-coord-env's scripted "
            f"policies (expected {ours / 'baselines'}): another distribution with a "
            "top-level 'baselines' package (e.g. OpenAI Baselines) shadows it. Use a "
            "separate virtual environment, or uninstall the other one and reinstall "
            "auv-coord-env (see docs/interop.md)"
        )
    return mod
