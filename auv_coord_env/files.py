"""Reading the project's files: YAML, the shipped data, scenario files (the bottom layer).

* :func:`yaml_load`: ``yaml.safe_load`` with YAML 1.2 floats (``3e-4``) that refuses a
  duplicate key (PyYAML would silently keep the last one).
* :func:`shipped_path`: a file shipped with the package (scenarios, hyperparameters,
  models), wherever the package is installed: the checkout's ``configs/`` and
  ``baselines/models/``, or their copies below ``auv_coord_env/_data/`` in a wheel
  (``importlib.resources``); :func:`shipped_model` / :func:`list_models` for the models.
* :func:`atomic_write` / :func:`atomic_write_text`: write a result file so that a
  killed run never leaves a half-written one (a temporary file in the same folder, then
  ``os.replace``).
* :func:`read_scenario`: a scenario file as plain data - its descriptive keys
  (``name``, ``description``, ``seed``, ``autopilot_model``) and its environment keys,
  not yet validated against the environment's configuration
  (:func:`auv_coord_env.envs.config.load_scenario` does that).

Nothing here imports the environment layer.
"""

from __future__ import annotations

import json
import os
import re
import tempfile
from collections.abc import Iterator, Mapping
from contextlib import contextmanager
from dataclasses import dataclass, field
from importlib import resources
from os import PathLike
from pathlib import Path
from types import MappingProxyType
from typing import IO, Any

import yaml

__all__ = [
    "METADATA_KEYS",
    "SCENARIO_SUFFIXES",
    "ScenarioFile",
    "atomic_savefig",
    "atomic_write",
    "atomic_write_text",
    "list_models",
    "list_scenarios",
    "read_scenario",
    "scenario_dir",
    "scenario_path",
    "shipped_model",
    "shipped_path",
    "yaml_load",
]

# --------------------------------------------------------------------------- YAML
class _Loader(yaml.SafeLoader):
    """SafeLoader that reads ``3e-4`` and ``1.0e6`` as floats (YAML 1.2; PyYAML's YAML 1.1
    resolver keeps them as strings) and raises on a duplicate mapping key."""

    def construct_mapping(self, node: yaml.MappingNode, deep: bool = False) -> dict:
        seen: dict[Any, Any] = {}
        for key_node, _ in node.value:
            key = self.construct_object(key_node, deep=deep)
            if key in seen:
                mark = key_node.start_mark
                raise yaml.constructor.ConstructorError(
                    None, None, f"duplicate key {key!r} (line {mark.line + 1}); each key may "
                    "appear once", mark)
            seen[key] = True
        return super().construct_mapping(node, deep=deep)


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"""^(?:[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?(?:[eE][-+]?[0-9]+)?
                |[-+]?\.[0-9_]+(?:[eE][-+]?[0-9]+)?
                |[-+]?\.(?:inf|Inf|INF)
                |\.(?:nan|NaN|NAN))$""", re.X),
    list("-+0123456789."),
)


def yaml_load(text_or_stream: Any) -> Any:
    """``yaml.safe_load`` with YAML 1.2 floats; a duplicate key raises ``yaml.YAMLError``."""
    return yaml.load(text_or_stream, Loader=_Loader)


# ------------------------------------------------------------------ atomic writes
def _umask() -> int:
    mask = os.umask(0)  # the only way to read it; set straight back
    os.umask(mask)
    return mask


_FILE_MODE = 0o666 & ~_umask()  # what open(path, "w") would give a new file


@contextmanager
def atomic_write(path: str | PathLike, mode: str = "w", *, newline: str | None = None,
                 encoding: str = "utf-8") -> Iterator[Any]:
    """Open ``path`` for writing so that it appears complete or not at all.

    Yields a file object on a temporary file in the same folder (so the rename stays on
    one file system); when the block ends without an exception the data is flushed and
    fsynced and the file renamed over ``path`` (``os.replace``, atomic on POSIX and
    Windows).  On an exception (or a kill) ``path`` keeps its previous content, or
    stays absent; the temporary file is removed (a SIGKILL can leave a hidden
    ``.NAME.*.tmp`` beside it, never a partial ``NAME``).

    Parameters
    ----------
    path
        The final file.
    mode
        ``"w"`` (text) or ``"wb"`` (binary).
    newline, encoding
        As for :func:`open` (text mode only).
    """
    if mode not in ("w", "wb"):
        raise ValueError(f"mode: must be 'w' or 'wb', got {mode!r}")
    p = Path(path)
    fd, tmp = tempfile.mkstemp(dir=p.parent, prefix=f".{p.name}.", suffix=".tmp")
    try:
        os.chmod(tmp, _FILE_MODE)  # mkstemp makes it 0600
        fh: IO[Any]
        if mode == "wb":
            fh = os.fdopen(fd, "wb")
        else:
            fh = os.fdopen(fd, "w", newline=newline, encoding=encoding)
        with fh:
            yield fh
            fh.flush()
            os.fsync(fh.fileno())
        os.replace(tmp, p)
    except BaseException:
        try:
            os.unlink(tmp)
        except FileNotFoundError:
            pass
        raise


def atomic_write_text(path: str | PathLike, text: str) -> Path:
    """Write ``text`` (UTF-8) to ``path`` atomically (:func:`atomic_write`); returns it."""
    with atomic_write(path) as fh:
        fh.write(text)
    return Path(path)


def atomic_savefig(fig: Any, path: str | PathLike, **kwargs: Any) -> Path:
    """``fig.savefig(path, **kwargs)`` atomically (:func:`atomic_write`); the format is
    the suffix of ``path``."""
    p = Path(path)
    with atomic_write(p, "wb") as fh:
        fig.savefig(fh, format=p.suffix.lstrip(".") or None, **kwargs)
    return p


# ------------------------------------------------------------------ shipped data
#: Where the checkout keeps each shipped folder (parts below the repository root) and
#: where the wheel installs it (below ``auv_coord_env/_data/``; the ``package-dir``
#: mapping of pyproject.toml).  The one place that knows both layouts.
_SHIPPED: dict[str, tuple[tuple[str, ...], tuple[str, ...]]] = {
    "configs": (("configs",), ("_data", "configs")),
    "models": (("baselines", "models"), ("_data", "models")),
}


def _installed_root() -> Path | None:
    """``auv_coord_env/_data`` of an installed wheel, None in a source checkout."""
    root = resources.files("auv_coord_env") / "_data"
    if not root.is_dir():
        return None
    if not isinstance(root, Path):  # e.g. a zipped install: the loaders want real files
        raise RuntimeError(f"auv_coord_env: the shipped data at {root} is not on the file "
                           "system; install the wheel unzipped (pip install does)")
    return root.parent


def shipped_path(kind: str, *parts: str) -> Path:
    """A file or folder shipped with the package, wherever the package is installed.

    Parameters
    ----------
    kind : {"configs", "models"}
        ``"configs"``: the hyperparameter files and ``scenarios/`` (``configs/`` of the
        checkout); ``"models"``: the shipped trained models (``baselines/models/``).
    *parts : str
        Path parts below that folder, e.g. ``shipped_path("configs", "ppo.yaml")``.

    Returns
    -------
    Path
        In a wheel install, below ``auv_coord_env/_data/`` (read with
        ``importlib.resources``); in a source checkout (editable install or
        ``PYTHONPATH``), the checkout's own folder.  The path may not exist.
    """
    if kind not in _SHIPPED:
        raise ValueError(f"kind: expected one of {list(_SHIPPED)}, got {kind!r}")
    source, installed = _SHIPPED[kind]
    root = _installed_root()
    base = Path(__file__).resolve().parent.parent.joinpath(*source) if root is None \
        else root.joinpath(*installed)
    return base.joinpath(*parts)


def list_models() -> list[str]:
    """Names of the shipped models (folders of ``shipped_path("models")``)."""
    d = shipped_path("models")
    return sorted(p.name for p in d.iterdir() if p.is_dir()) if d.is_dir() else []


def shipped_model(name: str) -> Path:
    """The folder of the shipped model ``name`` (one of :func:`list_models`)."""
    path = shipped_path("models", name)
    if "/" in name or "\\" in name or not path.is_dir():
        raise FileNotFoundError(f"model: no shipped model {name!r}; shipped: {list_models()}")
    return path


# ------------------------------------------------------------------ scenario files
#: Descriptive keys of a scenario file that are not environment keys.
METADATA_KEYS = ("name", "description", "seed", "autopilot_model")

#: Suffixes of scenario files: YAML, or JSON for ``.json``.
SCENARIO_SUFFIXES = (".yaml", ".yml", ".json")


def scenario_dir() -> Path:
    """The shipped scenario files' folder (``configs/scenarios/`` of the checkout)."""
    return shipped_path("configs", "scenarios")


def list_scenarios() -> list[str]:
    """Names of the shipped scenarios (files in :func:`scenario_dir`)."""
    d = scenario_dir()
    if not d.is_dir():
        return []
    return sorted(p.stem for p in d.glob("*.yaml"))


def scenario_path(spec: str | PathLike) -> Path:
    """The file of ``spec``: an existing path, or the name of a shipped scenario."""
    if not isinstance(spec, (str, PathLike)):
        raise TypeError(f"scenario: expected a file path or a scenario name, got {spec!r}")
    path = Path(spec)
    if path.is_dir():
        raise IsADirectoryError(f"scenario: {str(spec)!r} is a directory, expected a YAML or "
                                f"JSON file or a shipped scenario name {list_scenarios()}")
    if path.exists():
        return path
    if path.suffix or path.parent != Path("."):
        raise FileNotFoundError(f"scenario: no file {str(spec)!r}; shipped scenarios: "
                                f"{list_scenarios()}")
    shipped = scenario_dir() / f"{spec}.yaml"
    if shipped.exists():
        return shipped
    raise FileNotFoundError(
        f"scenario: no file {str(spec)!r} and no shipped scenario of that name; shipped: "
        f"{list_scenarios()}"
    )


@dataclass(frozen=True)
class ScenarioFile:
    """A scenario file as read: descriptive keys and environment keys (not validated).

    ``path``; ``name`` (default: the file's stem); ``description``; ``seed`` (the default
    seed of ``auv-coord simulate``, None if not given); ``autopilot_model`` (the vehicle
    preset the scripted autopilots assume, None: the config's own vehicle); ``keys``
    (read-only mapping of the environment keys as written).
    """

    path: Path
    name: str
    description: str
    seed: int | None
    autopilot_model: str | None
    keys: Mapping[str, Any] = field(repr=False)


def _read_mapping(path: Path) -> dict[str, Any]:
    if path.suffix.lower() not in SCENARIO_SUFFIXES:
        raise ValueError(f"scenario: {path}: expected a YAML or JSON file (suffix one of "
                         f"{list(SCENARIO_SUFFIXES)}), got suffix {path.suffix!r}")
    try:
        text = path.read_bytes().decode("utf-8")
    except UnicodeDecodeError as exc:
        raise ValueError(f"{path}: not valid UTF-8 text ({exc})") from None
    json_file = path.suffix.lower() == ".json"
    try:
        data = json.loads(text, object_pairs_hook=_unique_pairs) if json_file \
            else yaml_load(text)
    except (json.JSONDecodeError, yaml.YAMLError, ValueError) as exc:
        kind = "JSON" if json_file else "YAML"
        raise ValueError(f"{path}: not valid {kind} ({exc})") from None
    if data is None:
        data = {}
    if not isinstance(data, dict):
        raise TypeError(
            f"{path}: a scenario file must hold a mapping of config keys, got "
            f"{type(data).__name__}"
        )
    return data


def _unique_pairs(pairs: list[tuple[str, Any]]) -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in pairs:
        if key in out:
            raise ValueError(f"duplicate key {key!r}; each key may appear once")
        out[key] = value
    return out


#: Keys that make no sense inside a scenario file, and why.
FORBIDDEN_KEYS: dict[str, str] = {
    "preset": "a scenario file starts from the defaults (the paper's setup); write its keys "
              "out instead",
    "scenario": "scenario files do not nest",
}


def read_scenario(spec: str | PathLike) -> ScenarioFile:
    """Read a scenario file (a path, or the name of a shipped scenario).

    Raises ``FileNotFoundError`` (no such file), ``ValueError`` (not UTF-8, not valid
    YAML / JSON, a duplicate key, a bad ``seed``) or ``TypeError`` (not a mapping, a
    forbidden key, a descriptive key of the wrong type); every message starts with the
    file name.  The environment keys are validated by the config layer.
    """
    path = scenario_path(spec)
    data = _read_mapping(path)
    for key, why in FORBIDDEN_KEYS.items():
        if key in data:
            raise TypeError(f"{path}: key {key!r} is not allowed in a scenario file ({why})")
    meta = {k: data.pop(k) for k in METADATA_KEYS if k in data}
    for key in ("name", "description", "autopilot_model"):
        if key in meta and not isinstance(meta[key], str):
            raise TypeError(f"{path}: {key}: expected a string, got {meta[key]!r}")
    seed = meta.get("seed")
    if seed is not None and (isinstance(seed, bool) or not isinstance(seed, int) or seed < 0):
        raise ValueError(f"{path}: seed: must be an integer >= 0 or null, got {seed!r}")
    return ScenarioFile(
        path=path, name=meta.get("name", path.stem), description=meta.get("description", ""),
        seed=seed, autopilot_model=meta.get("autopilot_model"),
        keys=MappingProxyType(data),
    )
