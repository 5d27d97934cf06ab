"""Communication faults: auv_coord_env.faults.network (delay, loss, rate, switching)."""

from __future__ import annotations

import math

import numpy as np
import pytest

from auv_coord_env.comms import SlotTable
from auv_coord_env.faults import GilbertElliott, LinkFaults, Network, TopologySchedule
from auv_coord_env.graph import CommGraph, complete, figure1, random_spanning_tree

DT = 0.1
FIELDS = (
    "leader_weight", "leader_depth", "leader_depth_rate", "weight", "valid", "age",
    "depth", "depth_rate", "pitch", "pitch_rate", "message",
)


def ramp(b: int, n: int, step: int) -> dict[str, np.ndarray]:
    """Packets whose value encodes (world, vehicle, send step): v = step + 100 j + 1000 b."""
    v = step + 100.0 * np.arange(n) + 1000.0 * np.arange(b)[:, None]
    return {
        "depth": v, "depth_rate": v + 0.1, "pitch": v + 0.2, "pitch_rate": v + 0.3,
        "message": np.stack([v + 0.4, v + 0.5], axis=-1),
        "desired_depth": np.full(b, 10.0 * step), "desired_depth_rate": np.full(b, 0.5),
    }


def run(net: Network, steps: int, b: int, start: int = 0):
    """Deliver ``steps`` ramp steps, yield (step, inbox)."""
    for s in range(start, start + steps):
        yield s, net.deliver(s * DT, **ramp(b, net.n_vehicles, s))


def sender_of(net: Network) -> np.ndarray:
    return net.slots.source


# ------------------------------------------------------------------ ideal path
def _weighted_graph(rng: np.random.Generator) -> CommGraph:
    g = random_spanning_tree(7, rng, extra_edges=12, leader_links=2)
    return CommGraph(g.adjacency * rng.uniform(0.1, 3.0, g.adjacency.shape))


@pytest.mark.parametrize("general", [False, True], ids=["fast", "general"])
@pytest.mark.parametrize("which", ["figure1", "random", "weighted"])
def test_all_faults_off_equals_ideal_slot_table_exactly(which, general):
    rng = np.random.default_rng(3)
    graph = {
        "figure1": figure1(),
        "random": random_spanning_tree(6, rng, extra_edges=5),
        "weighted": _weighted_graph(rng),
    }[which]
    b, n = 3, graph.n_vehicles
    table = SlotTable.from_graph(graph)
    # a "schedule" that switches to the same graph forces the general code path
    topo = TopologySchedule(switches=[(0.0, graph)]) if general else None
    net = Network(graph, topology=topo, dt=DT, batch_shape=(b,))
    net.reset(np.random.default_rng(0))
    for step in range(5):
        args = {
            "depth": rng.normal(size=(b, n)), "depth_rate": rng.normal(size=(b, n)),
            "pitch": rng.normal(size=(b, n)), "pitch_rate": rng.normal(size=(b, n)),
            "message": rng.uniform(-1, 1, size=(b, n, 2)),
            "desired_depth": rng.normal(size=b), "desired_depth_rate": rng.normal(size=b),
        }
        got, want = net.deliver(step * DT, **args), table.deliver(**args)
        for name in FIELDS:
            g, w = getattr(got, name), getattr(want, name)
            assert g.shape == w.shape and g.dtype == w.dtype, name
            assert np.array_equal(g, w), name
    st = net.status()
    assert not st["disconnected"].any() and not st["isolated"].any()
    assert np.array_equal(st["n_inputs"], np.broadcast_to((graph.adjacency[1:] > 0).sum(1), (b, n)))
    assert not st["leader_age"].any() and st["step"].tolist() == [5] * b
    assert np.array_equal(st["adjacency"], np.broadcast_to(graph.adjacency, (b, n + 1, n + 1)))


def test_fault_free_network_draws_no_random_numbers():
    rng = np.random.default_rng(5)
    before = rng.bit_generator.state
    net = Network(figure1(), dt=DT, batch_shape=2)
    net.reset(rng)
    list(run(net, 3, 2))
    assert rng.bit_generator.state == before


# ----------------------------------------------------------------------- delay
@pytest.mark.parametrize("k", [1, 3])
def test_delay_shifts_received_data_by_exactly_k_steps(k):
    graph = complete(4)
    b = 2
    net = Network(graph, faults=LinkFaults(delay_steps=k), dt=DT, batch_shape=(b,))
    net.reset(np.random.default_rng(0))
    src = sender_of(net)
    world = np.arange(b)[:, None, None]
    for s, inbox in run(net, 12, b):
        sent = max(s - k, 0)  # before step k: the handshake's step-0 packet
        expect = sent + 100.0 * src[None] + 1000.0 * world
        assert np.array_equal(inbox.depth, np.broadcast_to(expect, inbox.depth.shape))
        assert np.array_equal(inbox.message[..., 1], expect + 0.5)
        assert np.allclose(inbox.age, (s - sent) * DT, rtol=0, atol=1e-12)
        if s >= k:
            assert np.all(inbox.age == k * DT)
        # leader link ideal by default
        assert np.all(inbox.leader_depth[:, 0] == 10.0 * s)


def test_per_link_delay_shifts_each_link_by_its_own_steps():
    b, n = 2, 3
    adj = complete(n).adjacency.copy()
    adj[1:, 0] = 1.0  # every follower hears every other one and v0
    graph = CommGraph(adj)
    table = np.zeros((n + 1, n + 1), dtype=int)
    table[1, 2], table[1, 3], table[3, 1] = 2, 5, 1  # links 2->1, 3->1, 1->3
    table[2, 0] = 3  # the leader link 0->2 (needs leader_faults)
    net = Network(graph, faults=LinkFaults(delay_steps=1, link_delay_steps=table.tolist(),
                                           leader_faults=True), dt=DT, batch_shape=(b,))
    assert net.faults.max_delay_steps == 6
    net.reset(np.random.default_rng(0))
    src = sender_of(net)
    world = np.arange(b)[:, None]
    for s, inbox in run(net, 12, b):
        for i in range(n):
            for k in range(src.shape[1]):
                j = src[i, k]
                if j < 0:
                    continue
                sent = max(s - 1 - table[i + 1, j + 1], 0)  # step-0 handshake before
                want = sent + 100.0 * j + 1000.0 * world[:, 0]
                assert np.array_equal(inbox.depth[:, i, k], want), (s, i, j)
                assert np.allclose(inbox.age[:, i, k], (s - sent) * DT, atol=1e-12)
        for i in range(n):
            sent = max(s - 1 - table[i + 1, 0], 0)
            assert np.all(inbox.leader_depth[:, i] == 10.0 * sent), (s, i)


def test_per_link_delay_is_validated():
    with pytest.raises(ValueError, match="link_delay_steps: must be a square"):
        LinkFaults(link_delay_steps=[[0, 1], [0]])
    with pytest.raises(ValueError, match=r"link_delay_steps\[1\]\[0\]: must be an integer >= 0"):
        LinkFaults(link_delay_steps=[[0, 0], [-1, 0]])
    with pytest.raises(ValueError, match="column 0.*leader_faults"):
        LinkFaults(link_delay_steps=[[0, 0], [2, 0]])
    with pytest.raises(ValueError, match="faults.link_delay_steps: has shape"):
        Network(figure1(), faults=LinkFaults(link_delay_steps=[[0, 0], [0, 0]]), dt=DT)
    f = LinkFaults(link_delay_steps=np.zeros((4, 4), dtype=int))
    assert f.link_delay_steps == ((0,) * 4,) * 4 and f.max_delay_steps == 0
    assert f == LinkFaults(link_delay_steps=[[0] * 4] * 4)  # hashable, comparable


def test_delay_without_handshake_leaves_slots_invalid_until_first_arrival():
    k = 2
    net = Network(figure1(), faults=LinkFaults(delay_steps=k, initial_handshake=False), dt=DT)
    net.reset(np.random.default_rng(0))
    for s, inbox in run(net, 5, 1):
        st = net.status()
        if s < k:
            assert not inbox.valid.any() and not inbox.weight.any()
            # v2 and v3 hear only followers: nothing to hold yet -> isolated, zero weights
            assert st["isolated"][0].tolist() == [False, True, True]
        else:
            assert inbox.valid[0, 1, 0] and inbox.valid[0, 2, :2].all()
            assert inbox.depth[0, 1, 0] == s - k  # v1's value sent k steps ago
            assert not st["isolated"].any()


def test_leader_faults_delay_the_leader_link_too():
    k = 2
    net = Network(figure1(), faults=LinkFaults(delay_steps=k, leader_faults=True), dt=DT)
    net.reset(np.random.default_rng(0))
    for s, inbox in run(net, 6, 1):
        sent = max(s - k, 0)
        assert inbox.leader_depth[0, 0] == 10.0 * sent
        assert inbox.leader_weight[0, 0] == 1.0
        assert math.isclose(net.status()["leader_age"][0, 0], (s - sent) * DT)


def test_jitter_keeps_newest_packet_by_send_time():
    d, j = 1, 3
    b = 4
    net = Network(
        complete(5), faults=LinkFaults(delay_steps=d, delay_jitter_steps=j), dt=DT,
        batch_shape=b,
    )
    net.reset(np.random.default_rng(1))
    prev = None
    ages = []
    for s, inbox in run(net, 200, b):
        if prev is not None:
            assert np.all(inbox.depth >= prev)  # never replaced by an older packet
        prev = inbox.depth
        if s >= d + j:
            ages.append(np.round(inbox.age[inbox.valid] / DT).astype(int))
    ages = np.concatenate(ages)
    assert ages.min() >= d and ages.max() <= d + j
    assert set(np.unique(ages)) == set(range(d, d + j + 1))


# ------------------------------------------------------------------------ loss
def _lost_fraction_and_runs(faults: LinkFaults, steps: int, b: int, seed: int):
    net = Network(complete(5), faults=faults, dt=DT, batch_shape=b)
    net.reset(np.random.default_rng(seed))
    lost = []
    for s, inbox in run(net, steps, b):
        if s >= 1:  # step 0 is the handshake
            lost.append(inbox.age > 0)
    lost_arr = np.stack(lost)[:, :, net.slots.source >= 0]  # (T, B, links)
    series = lost_arr.reshape(lost_arr.shape[0], -1).T  # (links, T)
    runs = []
    for row in series:
        edges = np.diff(np.concatenate([[0], row.astype(int), [0]]))
        starts, ends = np.flatnonzero(edges == 1), np.flatnonzero(edges == -1)
        keep = (starts > 0) & (ends < row.size)  # drop runs cut by the window
        runs.append(ends[keep] - starts[keep])
    return series.mean(), series.size, np.concatenate(runs)


def test_bernoulli_loss_rate_converges_within_three_sigma():
    p = 0.3
    frac, count, runs = _lost_fraction_and_runs(LinkFaults(loss_probability=p), 400, 8, 11)
    assert abs(frac - p) < 3 * math.sqrt(p * (1 - p) / count)
    assert abs(runs.mean() - 1 / (1 - p)) < 0.05  # memoryless: short bursts


def test_gilbert_elliott_loss_is_stationary_and_bursty():
    ge = GilbertElliott(p_good_to_bad=0.05, p_bad_to_good=0.25, loss_in_good=0.0, loss_in_bad=1.0)
    assert math.isclose(ge.stationary_loss, 0.05 / 0.30)
    frac, count, runs = _lost_fraction_and_runs(LinkFaults(gilbert_elliott=ge), 600, 8, 12)
    p, rho = ge.stationary_loss, 1 - ge.p_good_to_bad - ge.p_bad_to_good
    sigma = math.sqrt(p * (1 - p) / count * (1 + rho) / (1 - rho))  # correlated samples
    assert abs(frac - p) < 3 * sigma
    assert abs(runs.mean() - ge.mean_bad_steps) < 0.05 * ge.mean_bad_steps


def test_gilbert_elliott_stationary_formula_with_partial_losses():
    ge = GilbertElliott(p_good_to_bad=0.2, p_bad_to_good=0.3, loss_in_good=0.1, loss_in_bad=0.6)
    want = (0.2 * 0.6 + 0.3 * 0.1) / 0.5
    assert math.isclose(ge.stationary_loss, want)
    frac, _, _ = _lost_fraction_and_runs(LinkFaults(gilbert_elliott=ge), 400, 8, 13)
    assert abs(frac - want) < 0.01


# ---------------------------------------------------------------- message rate
def test_message_period_gives_fresh_packets_every_k_steps():
    k = 3
    net = Network(complete(4), faults=LinkFaults(message_period_steps=k), dt=DT, batch_shape=2)
    net.reset(np.random.default_rng(0))
    src = sender_of(net)
    for s, inbox in run(net, 12, 2):
        assert np.allclose(inbox.age[inbox.valid], (s % k) * DT, atol=1e-12)
        fresh_step = s - s % k
        assert np.all(inbox.depth[:, src >= 0] % 100.0 == fresh_step)


def test_staggered_phases_round_robin():
    k = 3
    faults = LinkFaults(message_period_steps=k, staggered_phases=True)
    net = Network(complete(4), faults=faults, dt=DT)
    net.reset(np.random.default_rng(0))
    src = sender_of(net)
    for s, inbox in run(net, 10, 1):
        fresh = inbox.valid[0] & (inbox.age[0] == 0)
        if s == 0:
            assert fresh[src >= 0].all()  # the handshake
        else:
            assert np.array_equal(fresh, (src >= 0) & (src % k == s % k))


# ------------------------------------------------------------------- topology
def _adj(edges: list[tuple[int, int]], n: int = 3) -> np.ndarray:
    a = np.zeros((n + 1, n + 1))
    for i, j in edges:  # i hears j
        a[i, j] = 1.0
    return a


def test_switching_schedule_takes_effect_at_the_stated_time():
    g2 = _adj([(1, 0), (2, 0), (2, 1), (3, 2)])
    topo = TopologySchedule.schedule([(1.0, g2)])
    net = Network(figure1(), topology=topo, dt=DT)
    net.reset(np.random.default_rng(0))
    # union layout: v2 <- [v1], v3 <- [v1, v2]
    assert net.slots.source.tolist() == [[-1, -1], [0, -1], [0, 1]]
    for s, inbox in run(net, 15, 1):
        w, lw = inbox.weight[0], inbox.leader_weight[0]
        if s < 10:  # t = s * 0.1 < 1.0
            assert lw.tolist() == [1.0, 0.0, 0.0]
            assert w.tolist() == [[0, 0], [1.0, 0], [0.5, 0.5]]
            assert net.status()["graph_index"][0] == 0
        else:
            assert lw.tolist() == [1.0, 0.5, 0.0]
            assert w.tolist() == [[0, 0], [0.5, 0], [0.0, 1.0]]
            assert not inbox.valid[0, 2, 0]
            assert net.status()["graph_index"][0] == 1
            assert np.array_equal(net.adjacency[0], g2)
        assert np.allclose(w.sum(-1) + lw, 1.0)


def test_disconnection_is_reported_and_isolated_vehicle_holds_its_last_inbox():
    cut = _adj([(2, 1), (3, 1), (3, 2)])  # v1 no longer hears v0
    topo = TopologySchedule(switches=[(0.5, cut)])
    net = Network(figure1(), topology=topo, dt=DT)
    net.reset(np.random.default_rng(0))
    for s, inbox in run(net, 9, 1):
        st = net.status()
        if s < 5:
            assert not st["disconnected"].any()
            assert inbox.leader_depth_rate[0, 0] == 0.5
        else:
            assert st["disconnected"][0].tolist() == [True, True, True]
            assert st["isolated"][0].tolist() == [True, False, False]
            # v1 keeps its last reference: leader weight 1 and the z_d of step 4,
            # as a depth hold (no stale feed-forward rate)
            assert inbox.leader_weight[0, 0] == 1.0
            assert inbox.leader_depth[0, 0] == 10.0 * 4
            assert inbox.leader_depth_rate[0, 0] == 0.0
            # the others keep following their (working) neighbours
            assert inbox.depth[0, 1, 0] == s
    zero = Network(figure1(), faults=LinkFaults(isolation="zero"), topology=topo, dt=DT)
    zero.reset(np.random.default_rng(0))
    for s, inbox in run(zero, 7, 1):
        assert (inbox.leader_weight[0, 0] == 0.0) == (s >= 5)


def test_disconnected_cycle_without_isolation():
    cycle = _adj([(1, 0), (2, 3), (3, 2)])
    net = Network(
        CommGraph(_adj([(1, 0), (2, 1), (3, 2), (2, 3)])),
        topology=TopologySchedule(switches=[(0.2, cycle)]), dt=DT,
    )
    net.reset(np.random.default_rng(0))
    for s, _ in run(net, 4, 1):
        st = net.status()
        want = [False, s >= 2, s >= 2]
        assert st["disconnected"][0].tolist() == want
        assert not st["isolated"].any()


def test_markov_link_failures_reach_stationary_up_fraction():
    topo = TopologySchedule.markov(p_fail=0.1, p_recover=0.3)
    b, burn, steps = 10, 50, 1000
    net = Network(complete(4), topology=topo, dt=DT, batch_shape=b)
    net.reset(np.random.default_rng(21))
    exists = net.slots.source >= 0
    ups = []
    for s, inbox in run(net, steps, b):
        st = net.status()
        if s == 0:
            assert st["link_up"][:, exists].all()
        up = st["link_up"]
        assert not up[:, ~exists].any()
        # down links carry nothing (except in the frozen inbox of an isolated
        # receiver); weights renormalised over the working ones
        assert not inbox.weight[~up & ~st["isolated"][..., None]].any()
        has = st["n_inputs"] > 0
        tot = inbox.weight.sum(-1) + inbox.leader_weight
        assert np.allclose(tot[has], 1.0) and np.allclose(tot[~has & ~st["isolated"]], 0.0)
        if s >= burn:
            ups.append(up[:, exists])
    frac = np.mean(ups)
    p, rho, count = topo.stationary_up, 1 - 0.1 - 0.3, np.size(ups)
    assert math.isclose(p, 0.75)
    assert abs(frac - p) < 3 * math.sqrt(p * (1 - p) / count * (1 + rho) / (1 - rho))


def _reachable_from_leader(adjacency: np.ndarray) -> np.ndarray:
    """Per world, which vehicles have a directed path from v0 in ``A*`` (row = receiver),
    by a plain graph search: the reference for ``Network.disconnected``."""
    out = []
    for a in adjacency:
        seen, todo = {0}, [0]
        while todo:
            j = todo.pop()
            for i in np.nonzero(a[:, j] > 0)[0]:
                if int(i) not in seen:
                    seen.add(int(i))
                    todo.append(int(i))
        out.append([i + 1 in seen for i in range(a.shape[0] - 1)])
    return np.array(out)


def test_disconnected_follows_every_link_flip():
    """``disconnected`` searches again only when the links change (cached otherwise): on a
    chain whose links (the leader's too) fail and recover at random it stays what a fresh
    search of the working graph gives, step by step, and it changes during the run."""
    topo = TopologySchedule.markov(p_fail=0.2, p_recover=0.3, include_leader=True)
    chain = CommGraph(np.diag(np.ones(3), -1))  # v0 -> 1 -> 2 -> 3 (row = receiver)
    net = Network(chain, topology=topo, dt=DT, batch_shape=4)
    net.reset(np.random.default_rng(5))
    seen = set()
    for _ in run(net, 200, 4):
        want = ~_reachable_from_leader(net.adjacency)
        got = net.disconnected
        np.testing.assert_array_equal(got, want)
        got[...] = ~want  # the caller's copy: the cache keeps its own
        np.testing.assert_array_equal(net.disconnected, want)
        seen.add(want.tobytes())
    assert len(seen) > 5


def test_recovered_link_never_delivers_data_from_before_the_outage():
    # v2 <- v1 is down for 0.3 s <= t < 0.6 s; with a delay of 2 steps the slot
    # stays empty until the first packet sent after the recovery arrives.
    down = _adj([(1, 0), (2, 0), (3, 1), (3, 2)])
    up = _adj([(1, 0), (2, 1), (2, 0), (3, 1), (3, 2)])
    topo = TopologySchedule(switches=[(0.3, down), (0.6, up)])
    net = Network(CommGraph(up), faults=LinkFaults(delay_steps=2), topology=topo, dt=DT)
    net.reset(np.random.default_rng(0))
    for s, inbox in run(net, 11, 1):
        slot_valid = inbox.valid[0, 1, 0]
        assert slot_valid == (s < 3 or s >= 8)
        if s >= 8:
            assert inbox.depth[0, 1, 0] == s - 2 >= 6


def test_max_age_expires_held_packets():
    faults = LinkFaults(message_period_steps=5, max_age=0.25)
    for isolation in ("zero", "hold"):
        net = Network(figure1(), faults=LinkFaults(**{**vars(faults), "isolation": isolation}),
                      dt=DT)
        net.reset(np.random.default_rng(0))
        for s, inbox in run(net, 10, 1):
            fresh = (s % 5) * DT <= 0.25
            # v2 and v3 hear only followers: isolated while their packets are too old
            assert net.status()["isolated"][0].tolist() == [False, not fresh, not fresh]
            if isolation == "zero":
                assert inbox.valid[0, 2, :2].all() == fresh == inbox.weight[0, 1, 0]
            else:  # the last inbox is held: same weights, packets from the last fresh step
                assert inbox.weight[0, 1, 0] == 1.0 and inbox.valid[0, 2, :2].all()
                assert inbox.depth[0, 1, 0] == s - s % 5
                assert inbox.depth_rate[0, 1, 0] == (s - s % 5 + 0.1 if fresh else 0.0)
                assert inbox.pitch_rate[0, 1, 0] == s - s % 5 + 0.3
                assert math.isclose(inbox.age[0, 1, 0], (s % 5) * DT)


# ------------------------------------------------------------ seeds and reset
def _all_faults() -> tuple[LinkFaults, TopologySchedule]:
    ge = GilbertElliott(0.1, 0.3, 0.05, 0.8)
    faults = LinkFaults(
        delay_steps=1, delay_jitter_steps=2, loss_probability=0.1, gilbert_elliott=ge,
        message_period_steps=2, staggered_phases=True, leader_faults=True,
    )
    return faults, TopologySchedule.markov(0.05, 0.2, include_leader=True)


def _trace(seed: int) -> list[np.ndarray]:
    faults, topo = _all_faults()
    net = Network(complete(4), faults=faults, topology=topo, dt=DT, batch_shape=3)
    net.reset(np.random.default_rng(seed))
    out = []
    for _, inbox in run(net, 30, 3):
        out += [getattr(inbox, f).copy() for f in FIELDS]
    return out


def test_same_seed_same_sequence():
    a, b, c = _trace(7), _trace(7), _trace(8)
    assert all(np.array_equal(x, y) for x, y in zip(a, b))
    assert not all(np.array_equal(x, y) for x, y in zip(a, c))


def test_reset_with_mask_restarts_only_the_masked_worlds():
    net = Network(figure1(), faults=LinkFaults(delay_steps=2), dt=DT, batch_shape=2)
    net.reset(np.random.default_rng(0))
    list(run(net, 5, 2))
    net.reset(np.random.default_rng(1), mask=np.array([False, True]))
    assert net.status()["step"].tolist() == [5, 0]
    inbox = net.deliver(0.5, **ramp(2, 3, 5))
    assert np.isclose(inbox.age[0, 1, 0], 2 * DT) and inbox.age[1, 1, 0] == 0.0


def test_multi_dimensional_batch_shape():
    net = Network(figure1(), faults=LinkFaults(delay_steps=1), dt=DT, batch_shape=(2, 3))
    net.reset(np.random.default_rng(0))
    r = ramp(6, 3, 0)
    args = {k: v.reshape((2, 3) + v.shape[1:]) for k, v in r.items()}
    inbox = net.deliver(0.0, **args)
    assert inbox.weight.shape == (2, 3, 3, 2) and inbox.message.shape == (2, 3, 3, 2, 2)
    assert net.status()["disconnected"].shape == (2, 3, 3)
    ideal = Network(figure1(), dt=DT, batch_shape=(2, 3))
    ideal.reset(np.random.default_rng(0))
    want = SlotTable.from_graph(figure1()).deliver(**args)
    assert np.array_equal(ideal.deliver(0.0, **args).weight, want.weight)


# ------------------------------------------------------------------ bad input
@pytest.mark.parametrize(
    ("kwargs", "name"),
    [
        ({"delay_steps": -1}, "delay_steps"),
        ({"delay_jitter_steps": -2}, "delay_jitter_steps"),
        ({"loss_probability": 1.5}, "loss_probability"),
        ({"loss_probability": float("nan")}, "loss_probability"),
        ({"message_period_steps": 0}, "message_period_steps"),
        ({"max_age": -1.0}, "max_age"),
        ({"isolation": "surface"}, "isolation"),
    ],
)
def test_bad_link_faults_name_the_parameter(kwargs, name):
    with pytest.raises(ValueError, match=name):
        LinkFaults(**kwargs)


def test_bad_inputs_raise_errors_naming_the_parameter():
    with pytest.raises(TypeError, match="delay_steps"):
        LinkFaults(delay_steps=1.5)
    with pytest.raises(TypeError, match="bogus"):
        LinkFaults(bogus=1)
    with pytest.raises(ValueError, match="p_good_to_bad"):
        GilbertElliott(p_good_to_bad=-0.1, p_bad_to_good=0.5)
    with pytest.raises(ValueError, match="p_bad_to_good"):
        GilbertElliott(0.0, 0.0)
    with pytest.raises(TypeError, match="gilbert_elliott"):
        LinkFaults(gilbert_elliott=0.3)
    with pytest.raises(ValueError, match="p_fail"):
        TopologySchedule(p_fail=2.0)
    with pytest.raises(ValueError, match="switches"):
        TopologySchedule(switches=[(1.0, figure1()), (0.5, figure1())])
    with pytest.raises(ValueError, match="switches"):
        TopologySchedule(switches=[(-1.0, figure1())])
    with pytest.raises(TypeError, match="bogus"):
        Network(figure1(), dt=DT, bogus=True)
    with pytest.raises(ValueError, match="dt"):
        Network(figure1(), dt=0.0)
    with pytest.raises(ValueError, match="topology.switches"):
        Network(figure1(), dt=DT, topology=TopologySchedule(switches=[(1.0, complete(4))]))
    with pytest.raises(ValueError, match="n_slots"):
        Network(figure1(), dt=DT, n_slots=1)
    net = Network(figure1(), dt=DT, batch_shape=2)
    with pytest.raises(RuntimeError, match="reset"):
        net.deliver(0.0, **ramp(2, 3, 0))
    with pytest.raises(TypeError, match="rng"):
        net.reset(0)
    with pytest.raises(ValueError, match="mask"):
        net.reset(np.random.default_rng(0), mask=np.array([True]))
    net.reset(np.random.default_rng(0))
    bad = ramp(2, 3, 0)
    bad["depth"] = bad["depth"][:, :2]
    with pytest.raises(ValueError, match="depth"):
        net.deliver(0.0, **bad)
