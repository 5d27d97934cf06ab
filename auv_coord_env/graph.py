"""Extended communication graphs for coordinated depth control.

Implements the *extended communication graph* of Wang & Zhang (2018),
"Coordinated Depth Control of Multiple AUVs by Using Theory of Adaptive
Sliding Mode", Section 2.2: a directed graph over a virtual leader ``v0``
(the desired state) and the vehicles ``v1 .. vn``, with

* adjacency ``A* = [a*_ij]``, ``a*_ij > 0`` iff vehicle ``i`` receives
  from node ``j`` (row = receiver),
* degree ``Delta = diag(delta_ii)``, ``delta_ii = sum_j a*_ij``,
* Laplacian ``L_bar = Delta - A*``,
* normalized adjacency ``A``, ``a_ij = a*_ij / delta_ii`` (``a*_ij`` when
  ``delta_ii == 0``),
* normalized Laplacian ``L = I - A`` (eq. (11) gives the Figure 1 example),

and the coordinated error ``e = L theta`` (eq. (31)). When every vehicle has
a directed path from ``v0`` (a directed spanning tree rooted at ``v0``, the
condition of Theorems 3 and 4), ``L`` is invertible; for an acyclic graph
``A`` is nilpotent and ``L^{-1} = sum_{i=0}^{n} A^i`` (text after eq. (11)).

Only numpy is used.
"""

from __future__ import annotations

import operator
from collections import deque
from collections.abc import Callable, Iterable, Iterator
from dataclasses import dataclass
from functools import cached_property
from typing import Literal, NamedTuple

import numpy as np
from numpy.typing import ArrayLike

from .validation import check_keys, finite

__all__ = [
    "GRAPH_DICT_KEYS",
    "PRESET_NAMES",
    "CommGraph",
    "EdgeList",
    "adjacency_from_spec",
    "chain",
    "complete",
    "edge_list",
    "figure1",
    "from_follower_adjacency",
    "leader_ring",
    "make_graph",
    "random_spanning_tree",
    "star",
    "validate_adjacency",
]

# Above this many vehicles ``neighbour_average`` uses the O(edges) edge-list
# path; below it a dense matmul is faster (BLAS beats fancy indexing).
_DENSE_MAX_N = 64

# A normalized Laplacian with a larger condition number is treated as
# singular: its inverse would carry no meaningful digits.
_MAX_CONDITION = 1e12


def _readonly(arr: np.ndarray) -> np.ndarray:
    """Mark ``arr`` read-only so cached derived values cannot be mutated."""
    arr.setflags(write=False)
    return arr


class EdgeList(NamedTuple):
    """Edges ``j -> i`` of the normalized adjacency, sorted by ``dst`` then ``src``.

    Attributes
    ----------
    src : numpy.ndarray
        Sender node ``j`` of each edge (``int64``; ``0`` is the virtual leader).
    dst : numpy.ndarray
        Receiver vehicle ``i`` of each edge (``int64``, ``1 .. n``).
    weight : numpy.ndarray
        Normalized weight ``a_ij`` of each edge (``float64``).
    """

    src: np.ndarray
    dst: np.ndarray
    weight: np.ndarray


@dataclass(frozen=True, eq=False, repr=False)
class CommGraph:
    """Extended communication graph (paper Sec. 2.2) over the virtual leader v0 and vehicles v1..vn.

    Parameters
    ----------
    adjacency : array_like
        ``A*`` of shape ``(n+1, n+1)``; ``A*[i, j] > 0`` means vehicle ``i``
        receives state information from node ``j`` (row = receiver). Node 0
        is the virtual leader ``v0``. Entries must be finite and ``>= 0``,
        the diagonal and row 0 must be zero, and every vehicle needs a
        directed path from ``v0``. A read-only ``float64`` copy is stored.

    Raises
    ------
    ValueError
        If ``adjacency`` violates any of the conditions above, or if the
        normalized Laplacian is numerically singular.

    Notes
    -----
    The paper uses binary weights (``a*_ij = 1``); positive real weights are
    accepted and normalized row-wise like the binary case.
    Instances compare equal when their adjacency matrices are equal, and are
    hashable (the stored matrix is immutable).
    """

    adjacency: np.ndarray

    def __post_init__(self) -> None:
        adj = validate_adjacency(self.adjacency)
        # frozen dataclass: bypass __setattr__ once to store the validated copy
        object.__setattr__(self, "adjacency", adj)
        _check_reachable(adj)
        # Invertibility is implied by the spanning tree, but ill-conditioned
        # weights can still make L numerically singular: fail early.
        _ = self.normalized_laplacian_inverse

    # ------------------------------------------------------------------ basics
    def __eq__(self, other: object) -> bool:
        if not isinstance(other, CommGraph):
            return NotImplemented
        return bool(np.array_equal(self.adjacency, other.adjacency))

    def __hash__(self) -> int:
        return hash((self.adjacency.shape, self.adjacency.tobytes()))

    def __repr__(self) -> str:
        leaders = [int(i) + 1 for i in np.flatnonzero(self.leader_connected)]
        return (
            f"CommGraph(n_vehicles={self.n_vehicles}, n_edges={self.edges.src.size}, "
            f"hears_leader={leaders}, acyclic={self.is_acyclic})"
        )

    # ---------------------------------------------------------- derived values
    @cached_property
    def n_vehicles(self) -> int:
        """Number of vehicles ``n`` (the leader ``v0`` is not counted)."""
        return int(self.adjacency.shape[0] - 1)

    @cached_property
    def degree(self) -> np.ndarray:
        """Degree matrix ``Delta``, ``delta_ii = sum_j a*_ij`` (Sec. 2.2); shape ``(n+1, n+1)``."""
        return _readonly(np.diag(self.adjacency.sum(axis=1)))

    @cached_property
    def normalized_adjacency(self) -> np.ndarray:
        """Normalized adjacency ``A``.

        ``a_ij = a*_ij / delta_ii`` if ``delta_ii != 0`` else ``a*_ij``.

        Row 0 (the leader) stays zero; rows ``1..n`` sum to 1 (Sec. 2.2).
        """
        delta = self.adjacency.sum(axis=1)
        # delta_ii == 0 only for the leader row, which is all zero anyway
        scale = np.where(delta != 0.0, delta, 1.0)
        return _readonly(self.adjacency / scale[:, None])

    @cached_property
    def laplacian(self) -> np.ndarray:
        """Laplacian ``L_bar = Delta - A*`` (Sec. 2.2, eq. (11))."""
        return _readonly(self.degree - self.adjacency)

    @cached_property
    def normalized_laplacian(self) -> np.ndarray:
        """Normalized Laplacian ``L = I - A`` (Sec. 2.2, eq. (11)); ``e = L theta`` is eq. (31)."""
        return _readonly(np.eye(self.n_vehicles + 1) - self.normalized_adjacency)

    @cached_property
    def normalized_laplacian_inverse(self) -> np.ndarray:
        """Inverse ``L^{-1}``.

        Equals ``sum_{i=0}^{n} A^i`` for acyclic graphs (text after eq. (11)).

        Raises
        ------
        ValueError
            If ``L`` is numerically singular (condition number above 1e12).
        """
        lap = self.normalized_laplacian
        try:
            inv = np.linalg.inv(lap)
        except np.linalg.LinAlgError:
            inv = np.full_like(lap, np.inf)
        # 1-norm condition number from the inverse we need anyway (no extra SVD)
        cond = float(np.linalg.norm(lap, 1) * np.linalg.norm(inv, 1))
        if not np.isfinite(cond) or cond > _MAX_CONDITION:
            raise ValueError(
                f"adjacency: the normalized Laplacian L = I - A is numerically singular "
                f"(condition number {cond:.3g} > {_MAX_CONDITION:.0e}); use weights of "
                f"comparable magnitude"
            )
        return _readonly(inv)

    @cached_property
    def leader_connected(self) -> np.ndarray:
        """Boolean array, shape ``(n,)``: True where vehicle ``i`` hears ``v0`` (``a*_i0 > 0``)."""
        return _readonly(self.adjacency[1:, 0] > 0.0)

    def in_neighbours(self, i: int) -> tuple[int, ...]:
        """Nodes ``j`` that node ``i`` receives from (``a*_ij > 0``), sorted; ``0`` is the leader.

        Parameters
        ----------
        i : int
            Node index in ``0 .. n`` (``0`` returns the empty tuple).

        Returns
        -------
        tuple of int
            Sorted in-neighbour indices.
        """
        idx = operator.index(i)
        if not 0 <= idx <= self.n_vehicles:
            raise ValueError(f"i must be a node index in [0, {self.n_vehicles}], got {i!r}")
        return tuple(int(j) for j in np.flatnonzero(self.adjacency[idx] > 0.0))

    @cached_property
    def max_in_degree(self) -> int:
        """Largest number of in-neighbours over the vehicles (the leader counts as a neighbour)."""
        return int(np.count_nonzero(self.adjacency[1:] > 0.0, axis=1).max())

    @cached_property
    def edges(self) -> EdgeList:
        """Edge list ``(src, dst, weight)`` of the normalized adjacency.

        One entry per edge ``j -> i``.

        Sorted by receiver ``dst`` then sender ``src``; ``weight[k] = a_{dst[k], src[k]}``.
        """
        dst, src = np.nonzero(self.adjacency > 0.0)  # row-major: sorted by dst
        weight = self.normalized_adjacency[dst, src]
        return EdgeList(
            _readonly(src.astype(np.int64)),
            _readonly(dst.astype(np.int64)),
            _readonly(np.ascontiguousarray(weight, dtype=np.float64)),
        )

    @cached_property
    def is_acyclic(self) -> bool:
        """True when there is no directed cycle among the vehicles (then ``A`` is nilpotent)."""
        # Kahn's algorithm on the follower subgraph; the leader has no
        # in-edges so it can never lie on a cycle.
        follow = self.adjacency[1:, 1:] > 0.0
        indeg = follow.sum(axis=1)
        queue = deque(int(k) for k in np.flatnonzero(indeg == 0))
        removed = 0
        while queue:
            j = queue.popleft()
            removed += 1
            for i in np.flatnonzero(follow[:, j]):
                indeg[i] -= 1
                if indeg[i] == 0:
                    queue.append(int(i))
        return removed == self.n_vehicles

    @cached_property
    def _segment_starts(self) -> np.ndarray:
        # every vehicle has >= 1 in-edge (spanning tree), so no segment of the
        # dst-sorted edge list is empty and np.add.reduceat is exact
        return _readonly(np.searchsorted(self.edges.dst, np.arange(1, self.n_vehicles + 1)))

    # ------------------------------------------------------------- operations
    def neighbour_average(
        self,
        values: ArrayLike,
        method: Literal["auto", "dense", "sparse"] = "auto",
    ) -> np.ndarray:
        """Weighted in-neighbour average ``sum_j a_ij values_j`` for each vehicle.

        This is the ``A theta`` part of ``e = L theta = theta - A theta``
        (eq. (31)) restricted to the vehicles.

        Parameters
        ----------
        values : array_like
            Node values of shape ``(..., n+1)``; index 0 is the leader's value.
            Any leading batch shape is allowed.
        method : {"auto", "dense", "sparse"}, optional
            ``"dense"`` multiplies by ``A[1:, :].T``; ``"sparse"`` sums over
            the edge list (cost O(batch * edges)); ``"auto"`` picks dense for
            ``n <= 64`` and sparse above.

        Returns
        -------
        numpy.ndarray
            ``float64`` array of shape ``(..., n)`` with
            ``out[..., i-1] = sum_j a_ij values[..., j]`` for ``i = 1..n``.

        Raises
        ------
        ValueError
            If the last axis of ``values`` is not ``n+1`` or ``method`` is unknown.
        """
        vals = np.asarray(values, dtype=np.float64)
        n = self.n_vehicles
        if vals.ndim == 0 or vals.shape[-1] != n + 1:
            raise ValueError(
                f"values: expected shape (..., n+1) = (..., {n + 1}) with index 0 the "
                f"leader, got {vals.shape}"
            )
        if method == "auto":
            method = "dense" if n <= _DENSE_MAX_N else "sparse"
        if method == "dense":
            return vals @ self.normalized_adjacency[1:, :].T
        if method == "sparse":
            src, _, weight = self.edges
            contrib = vals[..., src] * weight  # (..., n_edges)
            return np.add.reduceat(contrib, self._segment_starts, axis=-1)
        raise ValueError(f"method must be one of 'auto', 'dense', 'sparse', got {method!r}")


# ---------------------------------------------------------------- validation
def validate_adjacency(adjacency: ArrayLike) -> np.ndarray:
    """Return a validated read-only float64 copy of ``adjacency`` (no reachability check).

    ``ValueError`` (naming the problem) for anything but a square ``(n+1, n+1)`` array of
    finite entries >= 0 with a zero diagonal and a zero row 0.
    """
    if np.iscomplexobj(adjacency):
        raise ValueError("adjacency: entries must be real, finite and >= 0, got complex values")
    _check_numeric_entries(adjacency)
    try:
        adj = np.array(adjacency, dtype=np.float64, copy=True)
    except (TypeError, ValueError) as exc:
        raise ValueError(
            f"adjacency: must be a numeric (n+1, n+1) array with entries >= 0 ({exc})"
        ) from exc
    if adj.ndim != 2 or adj.shape[0] != adj.shape[1]:
        raise ValueError(f"adjacency: must be a 2-D square (n+1, n+1) array, got shape {adj.shape}")
    if adj.shape[0] < 2:
        raise ValueError(
            f"adjacency: shape must be (n+1, n+1) with n >= 1 vehicle (at least 2x2), "
            f"got {adj.shape}"
        )
    if not np.all(np.isfinite(adj)):
        raise ValueError("adjacency: entries must be finite (no NaN or inf) and >= 0")
    if np.any(adj < 0.0):
        bad = [(int(i), int(j)) for i, j in np.argwhere(adj < 0.0)[:5]]
        raise ValueError(f"adjacency: entries must be >= 0, negative weights at (i, j) = {bad}")
    diag = np.flatnonzero(np.diag(adj))
    if diag.size:
        raise ValueError(
            f"adjacency: diagonal must be zero (no self-loops), non-zero at nodes {diag.tolist()}"
        )
    row0 = np.flatnonzero(adj[0])
    if row0.size:
        raise ValueError(
            f"adjacency: row 0 must be all zero (the virtual leader v0 receives from nobody), "
            f"non-zero in columns {row0.tolist()}"
        )
    # delta_ii = sum_j a*_ij must be finite, or a*_ij / delta_ii is 0 for every j
    # and the vehicle silently hears nobody (1e308 + 1e308 overflows)
    with np.errstate(over="ignore"):
        rows = adj.sum(axis=1)
    bad_rows = np.flatnonzero(~np.isfinite(rows))
    if bad_rows.size:
        raise ValueError(
            f"adjacency: the row sums (in-degrees) of rows {bad_rows.tolist()} overflow to "
            f"inf; use weights of a smaller magnitude (each row is normalised by its sum)"
        )
    return _readonly(adj)


def _check_numeric_entries(adjacency: ArrayLike) -> None:
    """``ValueError`` unless every entry is a real number (bool, int or float).

    ``np.array(..., dtype=float64)`` would parse the string ``"1"`` as 1.0: a graph given
    as text must fail, not be read silently.
    """
    if isinstance(adjacency, np.ndarray):
        kind = adjacency.dtype.kind
        if kind in "biuf":
            return
        if kind != "O":
            raise ValueError(
                f"adjacency: entries must be real numbers, got an array of dtype "
                f"{adjacency.dtype}")
        items: Iterable[object] = adjacency.ravel().tolist()
    else:
        items = _flatten(adjacency)
    for v in items:
        if isinstance(v, (str, bytes)) or not isinstance(v, (int, float, np.integer,
                                                              np.floating, np.bool_)):
            raise ValueError(f"adjacency: entries must be real numbers, got {v!r}")


def _flatten(value: object) -> Iterator[object]:
    """The leaves of nested lists/tuples/arrays (a scalar is its own leaf)."""
    if isinstance(value, np.ndarray):
        yield from value.ravel().tolist()
    elif isinstance(value, (list, tuple)):
        for v in value:
            yield from _flatten(v)
    else:
        yield value


def _check_reachable(adj: np.ndarray) -> None:
    """Raise unless every vehicle has a directed path from v0 (edges j -> i where A*[i, j] > 0)."""
    hears = adj > 0.0
    seen = np.zeros(adj.shape[0], dtype=bool)
    seen[0] = True
    queue = deque([0])
    while queue:
        j = queue.popleft()
        for i in np.flatnonzero(hears[:, j] & ~seen):
            seen[i] = True
            queue.append(int(i))
    missing = np.flatnonzero(~seen).tolist()
    if missing:
        raise ValueError(
            f"adjacency: vehicles {missing} have no path from the virtual leader v0; every "
            f"vehicle needs a directed path from v0 (a directed spanning tree rooted at v0)"
        )


def _as_int(value: object, name: str) -> int:
    """Return ``value`` as an int; TypeError naming ``name`` for bools and non-integers."""
    if isinstance(value, bool):
        raise TypeError(f"{name} must be an integer, got {value!r}")
    try:
        return operator.index(value)  # type: ignore[arg-type]
    except TypeError:
        raise TypeError(f"{name} must be an integer, got {value!r}") from None


def _check_n(n: object, *, minimum: int = 1) -> int:
    """Return ``n`` as an int, raising ValueError unless ``n >= minimum``."""
    value = _as_int(n, "n")
    if value < minimum:
        raise ValueError(f"n must be an integer number of vehicles >= {minimum}, got {value}")
    return value


def _empty(n: int) -> np.ndarray:
    return np.zeros((n + 1, n + 1), dtype=np.float64)


# ------------------------------------------------------------------- presets
def figure1() -> CommGraph:
    """The paper's Figure 1 graph (eq. (11)): v1 hears v0; v2 hears v1; v3 hears v1 and v2.

    Returns
    -------
    CommGraph
        Graph with ``n = 3`` vehicles.
    """
    adj = _empty(3)
    adj[1, 0] = 1.0
    adj[2, 1] = 1.0
    adj[3, 1] = adj[3, 2] = 1.0
    return CommGraph(adj)


def chain(n: int) -> CommGraph:
    """Chain: v1 hears v0, and v_i hears v_{i-1} for ``i = 2..n``.

    Parameters
    ----------
    n : int
        Number of vehicles, ``>= 1``.

    Returns
    -------
    CommGraph

    Raises
    ------
    ValueError
        If ``n < 1``.
    TypeError
        If ``n`` is not an integer.
    """
    n = _check_n(n)
    adj = _empty(n)
    idx = np.arange(1, n + 1)
    adj[idx, idx - 1] = 1.0
    return CommGraph(adj)


def star(n: int) -> CommGraph:
    """Star: every vehicle hears v0 directly (no follower links).

    Parameters
    ----------
    n : int
        Number of vehicles, ``>= 1``.

    Returns
    -------
    CommGraph

    Raises
    ------
    ValueError
        If ``n < 1``.
    TypeError
        If ``n`` is not an integer.
    """
    n = _check_n(n)
    adj = _empty(n)
    adj[1:, 0] = 1.0
    return CommGraph(adj)


def leader_ring(n: int) -> CommGraph:
    """Directed ring among the followers, entered from v0 at v1.

    v1 hears v0; v_i hears v_{i-1} for ``i >= 2``; and for ``n >= 2`` v1 also
    hears v_n, closing the cycle v1 -> v2 -> ... -> vn -> v1. For ``n == 1``
    this is just v1 hearing v0.

    Parameters
    ----------
    n : int
        Number of vehicles, ``>= 1``.

    Returns
    -------
    CommGraph

    Raises
    ------
    ValueError
        If ``n < 1``.
    TypeError
        If ``n`` is not an integer.
    """
    n = _check_n(n)
    adj = _empty(n)
    idx = np.arange(1, n + 1)
    adj[idx, idx - 1] = 1.0
    if n >= 2:
        adj[1, n] = 1.0
    return CommGraph(adj)


def complete(n: int) -> CommGraph:
    """Complete follower graph: v1 hears v0 and every vehicle hears every other vehicle.

    Parameters
    ----------
    n : int
        Number of vehicles, ``>= 1``.

    Returns
    -------
    CommGraph

    Raises
    ------
    ValueError
        If ``n < 1``.
    TypeError
        If ``n`` is not an integer.
    """
    n = _check_n(n)
    adj = _empty(n)
    adj[1:, 1:] = 1.0 - np.eye(n)
    adj[1, 0] = 1.0
    return CommGraph(adj)


def random_spanning_tree(
    n: int,
    rng: np.random.Generator,
    extra_edges: int = 0,
    leader_links: int | None = 1,
) -> CommGraph:
    """Random directed spanning tree rooted at v0, optionally with extra follower edges.

    Construction (all draws from ``rng``; binary weights):

    1. Shuffle the vehicles ``1..n`` into a random insertion order.
    2. If ``leader_links`` is an int ``k``: the first ``k`` vehicles in that
       order hear v0; each later vehicle picks its parent uniformly among the
       *vehicles* already inserted. Exactly ``k`` vehicles then hear v0.
       If ``leader_links`` is None: each vehicle picks its parent uniformly
       among all nodes already in the tree, leader included (a random
       recursive tree; the number of leader links is random, at least 1).
    3. Add ``extra_edges`` follower -> follower edges ``j -> i`` (``i != j``,
       both vehicles), drawn uniformly without replacement from the pairs
       that are not already edges. These may create cycles; the spanning
       tree keeps every vehicle reachable from v0.

    Parameters
    ----------
    n : int
        Number of vehicles, ``>= 1``.
    rng : numpy.random.Generator
        Source of randomness (the global ``np.random`` state is never used).
    extra_edges : int, optional
        Number of extra follower edges, ``0 <= extra_edges <= n(n-1) - t``
        where ``t`` is the number of follower -> follower tree edges.
    leader_links : int or None, optional
        Number of vehicles hearing v0 directly, ``1 <= leader_links <= n``,
        or None for the random recursive tree of step 2. Default 1.

    Returns
    -------
    CommGraph

    Raises
    ------
    TypeError
        If ``rng`` is not a ``numpy.random.Generator``, or ``n``,
        ``extra_edges`` or ``leader_links`` is not an integer.
    ValueError
        If ``n``, ``extra_edges`` or ``leader_links`` is out of range.
    """
    if not isinstance(rng, np.random.Generator):
        raise TypeError(
            f"rng must be a numpy.random.Generator (e.g. np.random.default_rng(seed)), "
            f"got {type(rng).__name__}"
        )
    n = _check_n(n)
    k = 0
    if leader_links is not None:
        k = _as_int(leader_links, "leader_links")
        if not 1 <= k <= n:
            raise ValueError(f"leader_links must be an integer in [1, {n}] or None, got {k}")
    extra = _as_int(extra_edges, "extra_edges")
    if extra < 0:
        raise ValueError(f"extra_edges must be an integer >= 0, got {extra}")

    adj = _empty(n)
    order = rng.permutation(np.arange(1, n + 1))
    for pos, vehicle in enumerate(order):
        if leader_links is None:
            # candidates: v0 plus the pos vehicles already inserted
            pick = int(rng.integers(0, pos + 1))
            parent = 0 if pick == 0 else int(order[pick - 1])
        elif pos < k:
            parent = 0
        else:
            parent = int(order[rng.integers(0, pos)])
        adj[vehicle, parent] = 1.0

    # candidate follower -> follower pairs (i receives from j) not yet edges
    free = (adj[1:, 1:] == 0.0) & ~np.eye(n, dtype=bool)
    cand = np.argwhere(free)
    if extra > cand.shape[0]:
        raise ValueError(
            f"extra_edges must be in [0, {cand.shape[0]}] for this tree with n={n}, got {extra}"
        )
    if extra:
        chosen = cand[rng.choice(cand.shape[0], size=extra, replace=False)]
        adj[chosen[:, 0] + 1, chosen[:, 1] + 1] = 1.0
    return CommGraph(adj)


def from_follower_adjacency(adj_followers: ArrayLike, leader_links: ArrayLike) -> CommGraph:
    """Build a graph from a follower adjacency and the vector of who hears v0.

    Parameters
    ----------
    adj_followers : array_like
        ``(n, n)`` matrix; entry ``[i-1, j-1] > 0`` means vehicle ``i`` hears
        vehicle ``j``.
    leader_links : array_like
        Length-``n`` vector; entry ``i-1 > 0`` (typically 1) means vehicle
        ``i`` hears v0, its value is the weight ``a*_i0``.

    Returns
    -------
    CommGraph
        Graph with ``A*[1:, 1:] = adj_followers`` and ``A*[1:, 0] = leader_links``.

    Raises
    ------
    ValueError
        On shape mismatch, or if the assembled ``adjacency`` is invalid.
    """
    fol = np.asarray(adj_followers, dtype=np.float64)
    lead = np.asarray(leader_links, dtype=np.float64)
    if fol.ndim != 2 or fol.shape[0] != fol.shape[1] or fol.shape[0] < 1:
        raise ValueError(
            f"adj_followers: must be a square (n, n) array with n >= 1, got {fol.shape}"
        )
    n = fol.shape[0]
    if lead.shape != (n,):
        raise ValueError(
            f"leader_links: must have shape ({n},) to match adj_followers, got {lead.shape}"
        )
    adj = _empty(n)
    adj[1:, 1:] = fol
    adj[1:, 0] = lead
    return CommGraph(adj)


def _figure1_n(n: int) -> CommGraph:
    if n != 3:
        raise ValueError(f"n: the paper's Figure 1 graph has exactly 3 vehicles, got n={n}")
    return figure1()


_SIZED_PRESETS: dict[str, Callable[[int], CommGraph]] = {
    "figure1": _figure1_n,
    "paper": _figure1_n,
    "chain": chain,
    "star": star,
    "leader_ring": leader_ring,
    "complete": complete,
}

PRESET_NAMES: tuple[str, ...] = (*_SIZED_PRESETS, "random_tree")
"""Names accepted by :func:`make_graph` (``"paper"`` is an alias of ``"figure1"``)."""


def make_graph(
    spec: str | ArrayLike | CommGraph,
    n: int | None = None,
    rng: np.random.Generator | int | None = None,
    *,
    extra_edges: int = 0,
    leader_links: int | None = 1,
) -> CommGraph:
    """Build a :class:`CommGraph` from a preset name, an adjacency matrix or a graph.

    Parameters
    ----------
    spec : str, array_like or CommGraph
        A preset name from :data:`PRESET_NAMES` (``"figure1"``/``"paper"``,
        ``"chain"``, ``"star"``, ``"leader_ring"``, ``"complete"``,
        ``"random_tree"``), an ``(n+1, n+1)`` adjacency ``A*``, or a
        ``CommGraph`` (returned as is).
    n : int, optional
        Number of vehicles. Required for the sized presets except
        ``"figure1"`` (which defaults to, and only allows, 3). For an array
        or a graph it is checked against the shape when given.
    rng : numpy.random.Generator or int, optional
        Required for ``"random_tree"``; an int is used as a seed for
        ``np.random.default_rng``.
    extra_edges, leader_links : optional
        Passed to :func:`random_spanning_tree`; only for ``"random_tree"``.

    Returns
    -------
    CommGraph

    Raises
    ------
    ValueError
        Unknown preset name, missing/mismatched ``n``, missing ``rng``, or
        random-tree options given for another spec.
    TypeError
        If ``rng`` is neither a Generator nor an int.
    """
    random_opts_given = extra_edges != 0 or leader_links != 1
    if isinstance(spec, str):
        name = spec.strip().lower()
        if name == "random_tree":
            if n is None:
                raise ValueError("n is required for preset 'random_tree'")
            if rng is None:
                raise ValueError(
                    "rng is required for preset 'random_tree' (a Generator or an int seed)"
                )
            if not isinstance(rng, np.random.Generator):
                if isinstance(rng, bool) or not isinstance(rng, (int, np.integer)):
                    raise TypeError(
                        "rng must be a numpy.random.Generator or an int seed, "
                        f"got {type(rng).__name__}"
                    )
                rng = np.random.default_rng(int(rng))
            return random_spanning_tree(n, rng, extra_edges=extra_edges, leader_links=leader_links)
        if name not in _SIZED_PRESETS:
            raise ValueError(
                f"spec: unknown graph preset {spec!r}; allowed names: {list(PRESET_NAMES)}"
            )
        if random_opts_given:
            raise ValueError("extra_edges and leader_links apply only to the 'random_tree' preset")
        if n is None:
            if name in ("figure1", "paper"):
                return figure1()
            raise ValueError(f"n is required for preset {name!r}")
        return _SIZED_PRESETS[name](_check_n(n))

    if random_opts_given:
        raise ValueError("extra_edges and leader_links apply only to the 'random_tree' preset")
    if n is not None:
        n = _check_n(n)
    shape = spec.adjacency.shape if isinstance(spec, CommGraph) else np.shape(spec)
    # report a size mismatch before any content validation of the matrix
    if n is not None and tuple(shape) != (n + 1, n + 1):
        raise ValueError(
            f"adjacency: expected shape (n+1, n+1) = ({n + 1}, {n + 1}) for n={n}, got {shape}"
        )
    return spec if isinstance(spec, CommGraph) else CommGraph(np.asarray(spec))


# ------------------------------------------------------------- spec parsing
#: Keys of a graph dict (:func:`adjacency_from_spec`).
GRAPH_DICT_KEYS: tuple[str, ...] = ("preset", "seed", "extra_edges", "leader_links", "edges")


def edge_list(name: str, edges: object, n: int) -> list[tuple[int, int, float]]:
    """``[[i, j], ...]`` or ``[[i, j, weight], ...]`` (vehicle i hears node j, 0 = v0) as
    ``(i, j, weight)`` triples, checked against ``n`` vehicles; errors name ``name[k]``."""
    if isinstance(edges, (str, bytes)) or not isinstance(edges, (list, tuple)):
        raise TypeError(
            f"{name}: expected a list of [i, j] (vehicle i hears node j), got {edges!r}")
    out = []
    for k, e in enumerate(edges):
        ok = isinstance(e, (list, tuple)) and len(e) in (2, 3) and all(
            isinstance(v, (int, np.integer)) and not isinstance(v, bool) for v in e[:2])
        if not ok or not (1 <= e[0] <= n and 0 <= e[1] <= n and e[0] != e[1]):
            raise ValueError(
                f"{name}[{k}]: expected [i, j] or [i, j, weight] with vehicle i in [1, {n}] "
                f"hearing node j in [0, {n}] (0 = v0), j != i; got {e!r}"
            )
        w = finite(f"{name}[{k}] weight", e[2], low=0.0) if len(e) == 3 else 1.0
        out.append((int(e[0]), int(e[1]), w))
    return out


def adjacency_from_spec(name: str, spec: object, n: int) -> np.ndarray:
    """The adjacency A* of a graph dict: ``{preset: ..., seed, extra_edges, leader_links}``
    (:func:`make_graph`) or ``{edges: [[i, j], ...]}`` for ``n`` vehicles; errors name
    ``name``."""
    d = check_keys(name, spec, GRAPH_DICT_KEYS)
    if "edges" in d:
        if len(d) != 1:
            raise TypeError(f"{name}: 'edges' takes no other key, got {sorted(d)}")
        adj = np.zeros((n + 1, n + 1))
        for i, j, w in edge_list(f"{name}.edges", d["edges"], n):
            adj[i, j] = w
        return adj
    if "preset" not in d:
        raise TypeError(f"{name}: a graph dict needs 'preset' or 'edges', got {dict(d)!r}")
    opts = {k: d[k] for k in ("extra_edges", "leader_links") if k in d}
    try:
        return make_graph(d["preset"], n, rng=d.get("seed"), **opts).adjacency
    except (TypeError, ValueError) as exc:
        raise type(exc)(f"{name}: {exc}") from None
