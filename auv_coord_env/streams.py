"""The random streams of B worlds: one generator for all, or one generator per world.

Every random draw of the environment (initial depths, model mismatch, disturbances,
the network's faults) comes from a :class:`Streams` and has the worlds as its leading
axis.  Two kinds:

* :class:`SharedStream` - one ``numpy.random.Generator`` for all worlds (what an env's
  ``reset(seed=s)`` makes): a draw of shape ``(B, ...)`` is one call on it;
* :class:`WorldStreams` - one generator per world: world b's numbers come from its own
  generator only, so a batch of B worlds draws exactly what B one-world runs with those
  generators draw (``(1, ...)`` and ``(...)`` draws give the same numbers).  The benchmark
  flies a policy's seeded episodes as one batch this way and gets the episodes of the
  one-at-a-time run.

``subset(mask)`` gives the streams of some worlds (a masked reset draws for those only).
Nothing here imports anything of the package.
"""

from __future__ import annotations

from collections.abc import Sequence
from typing import Protocol

import numpy as np

__all__ = ["SharedStream", "Streams", "WorldStreams", "as_streams", "is_streams"]


class Streams(Protocol):
    """Draws whose first axis is the worlds (``size[0]`` worlds)."""

    def random(self, size: tuple[int, ...]) -> np.ndarray: ...

    def uniform(self, low: float, high: float, size: tuple[int, ...]) -> np.ndarray: ...

    def standard_normal(self, size: tuple[int, ...]) -> np.ndarray: ...

    def integers(self, low: int, high: int, size: tuple[int, ...]) -> np.ndarray: ...

    def subset(self, mask: np.ndarray) -> Streams: ...

    def random_where(self, mask: np.ndarray, size: tuple[int, ...]) -> np.ndarray: ...


class SharedStream:
    """One generator for every world: each draw is one call on it."""

    def __init__(self, generator: np.random.Generator) -> None:
        if not isinstance(generator, np.random.Generator):
            raise TypeError(f"rng: expected a numpy.random.Generator, got "
                            f"{type(generator).__name__}")
        self.generator = generator

    def random(self, size: tuple[int, ...]) -> np.ndarray:
        return self.generator.random(size)

    def uniform(self, low: float, high: float, size: tuple[int, ...]) -> np.ndarray:
        return self.generator.uniform(low, high, size)

    def standard_normal(self, size: tuple[int, ...]) -> np.ndarray:
        return self.generator.standard_normal(size)

    def integers(self, low: int, high: int, size: tuple[int, ...]) -> np.ndarray:
        return self.generator.integers(low, high, size=size)

    def subset(self, mask: np.ndarray) -> SharedStream:
        return self

    def random_where(self, mask: np.ndarray, size: tuple[int, ...]) -> np.ndarray:
        """Uniforms for the worlds where ``mask`` (shape ``(mask.sum(),) + size[1:]``).

        Draws every world's numbers and keeps the masked ones, as this stream always has."""
        return self.generator.random(size)[np.asarray(mask, dtype=bool)]


class WorldStreams:
    """One generator per world; a draw of shape ``(B, ...)`` draws ``(...)`` from each."""

    def __init__(self, generators: Sequence[np.random.Generator]) -> None:
        gens = list(generators)
        if not gens or not all(isinstance(g, np.random.Generator) for g in gens):
            raise TypeError("rng: expected a non-empty sequence of numpy.random.Generator, "
                            f"one per world, got {generators!r}")
        self.generators = gens

    @property
    def n_worlds(self) -> int:
        return len(self.generators)

    def _size(self, size: tuple[int, ...]) -> tuple[int, ...]:
        size = tuple(int(n) for n in size)
        if not size or size[0] != len(self.generators):
            raise ValueError(f"size: a per-world draw needs the {len(self.generators)} worlds "
                             f"as its first axis, got {size}")
        return size

    def _fill(self, size: tuple[int, ...], method: str) -> np.ndarray:
        # each world's generator writes its row in place (``out=``): the same numbers as
        # ``g.random(size[1:])``, without a temporary per world and a stack (this runs
        # several times a step for every world of a faulty benchmark)
        size = self._size(size)
        out = np.empty(size)
        for g, row in zip(self.generators, out.reshape(size[0], -1)):
            getattr(g, method)(out=row)
        return out

    def random(self, size: tuple[int, ...]) -> np.ndarray:
        return self._fill(size, "random")

    def uniform(self, low: float, high: float, size: tuple[int, ...]) -> np.ndarray:
        rest = self._size(size)[1:]
        return np.stack([g.uniform(low, high, rest) for g in self.generators])

    def standard_normal(self, size: tuple[int, ...]) -> np.ndarray:
        return self._fill(size, "standard_normal")

    def integers(self, low: int, high: int, size: tuple[int, ...]) -> np.ndarray:
        rest = self._size(size)[1:]
        return np.stack([g.integers(low, high, size=rest) for g in self.generators])

    def subset(self, mask: np.ndarray) -> WorldStreams:
        m = np.asarray(mask, dtype=bool)
        if m.shape != (len(self.generators),):
            raise ValueError(f"mask: expected shape ({len(self.generators)},), got {m.shape}")
        return WorldStreams([g for g, keep in zip(self.generators, m) if keep])

    def random_where(self, mask: np.ndarray, size: tuple[int, ...]) -> np.ndarray:
        """Uniforms for the worlds where ``mask``, from those worlds' generators only."""
        return self.subset(mask).random((int(np.sum(mask)),) + tuple(size[1:]))


def is_streams(rng: object) -> bool:
    """Whether ``rng`` is a Generator or :class:`Streams` (what the draws accept)."""
    return isinstance(rng, (np.random.Generator, SharedStream, WorldStreams))


def as_streams(rng: object, n_worlds: int) -> Streams:
    """``rng`` as :class:`Streams`: a Generator (shared), a sequence of ``n_worlds``
    Generators (per world) or Streams already."""
    if isinstance(rng, (SharedStream, WorldStreams)):
        streams: Streams = rng
    elif isinstance(rng, np.random.Generator):
        return SharedStream(rng)
    elif isinstance(rng, Sequence) and not isinstance(rng, (str, bytes)):
        streams = WorldStreams(rng)
    else:
        raise TypeError(f"rng: expected a numpy.random.Generator or one per world, got "
                        f"{type(rng).__name__}")
    if isinstance(streams, WorldStreams) and streams.n_worlds != n_worlds:
        raise ValueError(f"rng: expected one generator per world ({n_worlds}), got "
                         f"{streams.n_worlds}")
    return streams
