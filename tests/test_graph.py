"""Tests for ``auv_coord_env.graph`` (paper Sec. 2.2, eq. (11))."""

from __future__ import annotations

import numpy as np
import pytest
from hypothesis import event, find, given, settings
from hypothesis import strategies as st

from auv_coord_env.graph import (
    PRESET_NAMES,
    CommGraph,
    chain,
    complete,
    figure1,
    from_follower_adjacency,
    leader_ring,
    make_graph,
    random_spanning_tree,
    star,
)

PROPERTY = settings(max_examples=50, deadline=None)


# --------------------------------------------------------------- strategies
@st.composite
def valid_adjacency(draw: st.DrawFn, max_n: int = 12) -> np.ndarray:
    """Random spanning tree rooted at v0 plus random extra edges (binary or positive weights)."""
    n = draw(st.integers(1, max_n))
    order = draw(st.permutations(list(range(1, n + 1))))
    adj = np.zeros((n + 1, n + 1))
    for pos, vehicle in enumerate(order):
        pick = draw(st.integers(0, pos))  # 0 = leader, else an already inserted vehicle
        adj[vehicle, 0 if pick == 0 else order[pick - 1]] = 1.0
    pair = st.tuples(st.integers(1, n), st.integers(0, n)).filter(lambda ij: ij[0] != ij[1])
    for i, j in draw(st.lists(pair, max_size=2 * n)):
        adj[i, j] = 1.0
    if draw(st.booleans()):
        # positive real weights on the same support
        w = draw(st.lists(st.floats(0.1, 10.0), min_size=adj.size, max_size=adj.size).map(np.array))
        adj = adj * w.reshape(adj.shape)
    return adj


# ------------------------------------------------------------ paper eq. (11)
def test_figure1_reproduces_eq11_exactly() -> None:
    g = figure1()
    a_star = np.array([[0, 0, 0, 0], [1, 0, 0, 0], [0, 1, 0, 0], [0, 1, 1, 0]], dtype=float)
    delta = np.diag([0.0, 1.0, 1.0, 2.0])
    a_norm = np.array([[0, 0, 0, 0], [1, 0, 0, 0], [0, 1, 0, 0], [0, 1 / 2, 1 / 2, 0]], dtype=float)
    l_bar = np.array([[0, 0, 0, 0], [-1, 1, 0, 0], [0, -1, 1, 0], [0, -1, -1, 2]], dtype=float)
    l_norm = np.array(
        [[1, 0, 0, 0], [-1, 1, 0, 0], [0, -1, 1, 0], [0, -1 / 2, -1 / 2, 1]], dtype=float
    )
    assert np.array_equal(g.adjacency, a_star)
    assert np.array_equal(g.degree, delta)
    assert np.array_equal(g.normalized_adjacency, a_norm)
    assert np.array_equal(g.laplacian, l_bar)
    assert np.array_equal(g.normalized_laplacian, l_norm)
    # L^{-1} = I + A + A^2 + A^3 (text after eq. (11)); exact in binary fractions
    neumann = sum(np.linalg.matrix_power(a_norm, k) for k in range(4))
    assert np.allclose(g.normalized_laplacian_inverse, neumann, rtol=0, atol=1e-15)
    assert np.array_equal(g.normalized_laplacian_inverse[3], np.array([1.0, 1.0, 0.5, 1.0]))


def test_figure1_derived_values() -> None:
    g = figure1()
    assert g.n_vehicles == 3
    assert g.leader_connected.tolist() == [True, False, False]
    assert [g.in_neighbours(i) for i in range(4)] == [(), (0,), (1,), (1, 2)]
    assert g.max_in_degree == 2
    src, dst, weight = g.edges
    assert src.tolist() == [0, 1, 1, 2]
    assert dst.tolist() == [1, 2, 3, 3]
    assert weight.tolist() == [1.0, 1.0, 0.5, 0.5]
    assert g.is_acyclic
    assert "n_vehicles=3" in repr(g)
    assert make_graph("paper") == g
    assert make_graph("figure1", n=3) == g
    assert from_follower_adjacency(g.adjacency[1:, 1:], [1, 0, 0]) == g


# ----------------------------------------------------- property-based checks
@PROPERTY
@given(valid_adjacency())
def test_normalized_laplacian_invertible(adj: np.ndarray) -> None:
    g = CommGraph(adj)
    lap, inv = g.normalized_laplacian, g.normalized_laplacian_inverse
    assert np.isfinite(np.linalg.cond(lap))
    assert np.allclose(lap @ inv, np.eye(g.n_vehicles + 1), rtol=0, atol=1e-9)
    assert np.all(np.diag(lap) == 1.0)


@PROPERTY
@given(valid_adjacency())
def test_acyclic_inverse_is_neumann_sum(adj: np.ndarray) -> None:
    g = CommGraph(adj)
    a = g.normalized_adjacency
    n = g.n_vehicles
    nilpotent = not np.any(np.linalg.matrix_power(a, n + 1))
    # A is nilpotent exactly when its support has no directed cycle
    assert g.is_acyclic == nilpotent
    event(f"acyclic={g.is_acyclic}")  # `pytest --hypothesis-show-statistics`: both occur
    if g.is_acyclic:
        neumann = sum(np.linalg.matrix_power(a, k) for k in range(n + 1))
        assert np.allclose(g.normalized_laplacian_inverse, neumann, rtol=0, atol=1e-12)


def test_the_graph_strategy_yields_acyclic_and_cyclic_graphs() -> None:
    # the Neumann-sum property above is only meaningful if acyclic graphs are drawn
    # (hypothesis.find raises NoSuchExample when the strategy never produces one)
    for acyclic in (True, False):
        adj = find(valid_adjacency(), lambda a, want=acyclic: CommGraph(a).is_acyclic == want,
                   settings=settings(database=None, max_examples=500))
        assert CommGraph(adj).is_acyclic == acyclic


@PROPERTY
@given(valid_adjacency())
def test_row_sums_of_normalized_adjacency(adj: np.ndarray) -> None:
    a = CommGraph(adj).normalized_adjacency
    rows = a.sum(axis=1)
    assert rows[0] == 0.0
    assert np.allclose(rows[1:], 1.0, rtol=0, atol=1e-12)


@PROPERTY
@given(valid_adjacency(), st.integers(0, 3), st.integers(0, 2**32 - 1))
def test_neighbour_average_dense_and_sparse_agree(adj: np.ndarray, batch: int, seed: int) -> None:
    g = CommGraph(adj)
    vals = np.random.default_rng(seed).uniform(-10, 10, size=(batch, 2, g.n_vehicles + 1))
    dense = g.neighbour_average(vals, method="dense")
    sparse = g.neighbour_average(vals, method="sparse")
    assert dense.shape == sparse.shape == (batch, 2, g.n_vehicles)
    assert np.allclose(dense, sparse, rtol=1e-12, atol=1e-12)
    # e = L theta (eq. (31)): theta_i - e_i is the neighbour average
    if batch:
        theta = vals[0, 0]
        e = g.normalized_laplacian @ theta
        assert np.allclose(theta[1:] - e[1:], dense[0, 0], rtol=0, atol=1e-12)


def test_neighbour_average_large_graph_paths_agree() -> None:
    g = random_spanning_tree(200, np.random.default_rng(7), extra_edges=300, leader_links=3)
    vals = np.random.default_rng(8).normal(size=(5, 201))
    auto = g.neighbour_average(vals)  # n > 64: edge-list path
    dense = g.neighbour_average(vals, method="dense")
    assert np.allclose(auto, dense, rtol=1e-12, atol=1e-12)


@pytest.mark.parametrize("graph", [figure1(), complete(5), leader_ring(4)])
def test_neighbour_average_batch_matches_loop(graph: CommGraph) -> None:
    n = graph.n_vehicles
    vals = np.random.default_rng(3).normal(size=(6, n + 1))
    a = graph.adjacency
    expected = np.empty((6, n))
    for b in range(6):
        for i in range(1, n + 1):
            expected[b, i - 1] = sum(a[i, j] * vals[b, j] for j in range(n + 1)) / a[i].sum()
    for method in ("auto", "dense", "sparse"):
        assert np.allclose(graph.neighbour_average(vals, method=method), expected, atol=1e-12)
    assert np.allclose(graph.neighbour_average(vals[2]), expected[2], atol=1e-12)


def test_neighbour_average_rejects_bad_input() -> None:
    g = figure1()
    with pytest.raises(ValueError, match=r"values: .*\(\.\.\., 4\)"):
        g.neighbour_average(np.zeros((2, 3)))
    with pytest.raises(ValueError, match="method"):
        g.neighbour_average(np.zeros(4), method="fast")  # type: ignore[arg-type]


# --------------------------------------------------------------- rejections
def test_rejects_vehicle_without_path_from_leader() -> None:
    adj = np.zeros((4, 4))
    adj[1, 0] = adj[2, 1] = 1.0  # vehicle 3 hears nobody
    with pytest.raises(ValueError, match=r"adjacency: vehicles \[3\] .*v0"):
        CommGraph(adj)
    # a follower cycle not fed by the leader is also unreachable
    adj = np.zeros((5, 5))
    adj[1, 0] = adj[2, 1] = adj[3, 4] = adj[4, 3] = 1.0
    with pytest.raises(
        ValueError, match=r"vehicles \[3, 4\] have no path from the virtual leader v0"
    ):
        CommGraph(adj)


@pytest.mark.parametrize(
    ("mutate", "pattern"),
    [
        (lambda a: a.__setitem__((2, 2), 1.0), "adjacency: diagonal must be zero"),
        (lambda a: a.__setitem__((3, 2), -1.0), "adjacency: entries must be >= 0"),
        (lambda a: a.__setitem__((0, 1), 1.0), "adjacency: row 0 must be all zero"),
        (lambda a: a.__setitem__((3, 1), np.nan), "adjacency: entries must be finite"),
        (lambda a: a.__setitem__((3, 1), np.inf), "adjacency: entries must be finite"),
    ],
)
def test_rejects_invalid_entries(mutate, pattern: str) -> None:
    adj = figure1().adjacency.copy()
    mutate(adj)
    with pytest.raises(ValueError, match=pattern):
        CommGraph(adj)


@pytest.mark.parametrize(
    "bad", [np.zeros((3, 4)), np.zeros(4), np.zeros((2, 2, 2)), np.zeros((1, 1)), np.zeros((0, 0))]
)
def test_rejects_wrong_shape(bad: np.ndarray) -> None:
    with pytest.raises(ValueError, match=r"adjacency: .*\(n\+1, n\+1\)"):
        CommGraph(bad)


def test_rejects_numerically_singular_laplacian() -> None:
    # v1 hears v0 with a vanishing weight: L's follower block becomes [[1, -1], [-1, 1]]
    adj = np.zeros((3, 3))
    adj[1, 0], adj[1, 2], adj[2, 1] = 1e-300, 1.0, 1.0
    with pytest.raises(ValueError, match="adjacency: .*singular"):
        CommGraph(adj)


@pytest.mark.parametrize("preset", [chain, star, leader_ring, complete])
def test_presets_reject_bad_n(preset) -> None:
    with pytest.raises(ValueError, match="n must be"):
        preset(0)
    with pytest.raises(ValueError, match="n must be"):
        preset(-2)
    with pytest.raises(TypeError, match="n must be an integer"):
        preset(2.5)
    with pytest.raises(ValueError, match="n must be"):
        random_spanning_tree(0, np.random.default_rng(0))


# ------------------------------------------------------------ presets/cycles
@pytest.mark.parametrize("graph", [leader_ring(2), leader_ring(5), complete(2), complete(6)])
def test_follower_cycles_are_accepted(graph: CommGraph) -> None:
    assert not graph.is_acyclic
    n = graph.n_vehicles
    assert np.allclose(
        graph.normalized_laplacian @ graph.normalized_laplacian_inverse, np.eye(n + 1), atol=1e-12
    )


@pytest.mark.parametrize("graph", [chain(1), chain(6), figure1(), star(1), star(4), leader_ring(1)])
def test_acyclic_presets(graph: CommGraph) -> None:
    assert graph.is_acyclic


def test_preset_structure() -> None:
    assert chain(4).in_neighbours(4) == (3,)
    assert star(3).leader_connected.tolist() == [True, True, True]
    assert leader_ring(4).in_neighbours(1) == (0, 4)
    assert leader_ring(4).in_neighbours(3) == (2,)
    c = complete(4)
    assert c.in_neighbours(1) == (0, 2, 3, 4)
    assert c.in_neighbours(2) == (1, 3, 4)
    assert c.max_in_degree == 4
    assert c.leader_connected.tolist() == [True, False, False, False]


# ---------------------------------------------------------- random trees
def test_random_spanning_tree_is_seeded() -> None:
    g1 = random_spanning_tree(10, np.random.default_rng(123), extra_edges=5)
    g2 = random_spanning_tree(10, np.random.default_rng(123), extra_edges=5)
    g3 = random_spanning_tree(10, np.random.default_rng(124), extra_edges=5)
    assert g1 == g2
    assert hash(g1) == hash(g2)
    assert g1 != g3


@pytest.mark.parametrize("rng", [None, 42, np.random.RandomState(0), np.random])
def test_random_spanning_tree_requires_generator(rng: object) -> None:
    with pytest.raises(TypeError, match="numpy.random.Generator"):
        random_spanning_tree(4, rng)  # type: ignore[arg-type]


@pytest.mark.parametrize("seed", range(5))
def test_random_spanning_tree_options(seed: int) -> None:
    rng = np.random.default_rng(seed)
    tree = random_spanning_tree(8, rng, leader_links=3)
    assert int(tree.leader_connected.sum()) == 3
    assert tree.edges.src.size == 8  # a tree: one parent per vehicle
    assert tree.is_acyclic
    recursive = random_spanning_tree(8, rng, leader_links=None)
    assert recursive.edges.src.size == 8 and recursive.leader_connected.any()
    dense = random_spanning_tree(5, rng, extra_edges=5 * 4 - 4)  # every follower pair
    assert np.array_equal(dense.adjacency[1:, 1:] > 0, ~np.eye(5, dtype=bool))
    with pytest.raises(ValueError, match="extra_edges"):
        random_spanning_tree(5, rng, extra_edges=5 * 4 - 3)
    with pytest.raises(ValueError, match="extra_edges"):
        random_spanning_tree(5, rng, extra_edges=-1)
    with pytest.raises(ValueError, match="leader_links"):
        random_spanning_tree(5, rng, leader_links=6)


# ------------------------------------------------------------- make_graph
def test_make_graph_specs() -> None:
    g = chain(3)
    assert make_graph(g) is g
    assert make_graph("chain", n=3) == g
    assert make_graph(g.adjacency.tolist(), n=3) == g
    assert make_graph("random_tree", n=6, rng=5) == random_spanning_tree(
        6, np.random.default_rng(5)
    )
    for name in PRESET_NAMES:
        built = make_graph(name, n=3, rng=np.random.default_rng(0))
        assert built.n_vehicles == 3
    with pytest.raises(ValueError, match=r"unknown graph preset 'ring'.*'leader_ring'"):
        make_graph("ring", n=3)
    with pytest.raises(ValueError, match=r"adjacency: expected shape .*\(5, 5\)"):
        make_graph(g.adjacency, n=4)
    with pytest.raises(ValueError, match="n: .*exactly 3"):
        make_graph("figure1", n=4)
    with pytest.raises(ValueError, match="n is required"):
        make_graph("star")
    with pytest.raises(ValueError, match="rng is required"):
        make_graph("random_tree", n=4)
    with pytest.raises(ValueError, match="n must be"):
        make_graph("complete", n=0)


# ----------------------------------------------------------- value object
def test_adjacency_is_a_readonly_copy_and_eq_hash() -> None:
    adj = figure1().adjacency.copy()
    g = CommGraph(adj)
    adj[2, 0] = 1.0  # mutating the input must not change the graph
    assert g == figure1()
    assert g.adjacency.dtype == np.float64
    with pytest.raises(ValueError, match="read-only"):
        g.adjacency[1, 0] = 2.0
    with pytest.raises(ValueError, match="read-only"):
        g.normalized_laplacian[1, 0] = 2.0
    assert len({g, figure1(), chain(3)}) == 2
    assert g != chain(3)
    assert g != "figure1"
