"""Channel: FIFO order, reordering, loss, duplicates, latest() and its age, counters that add up,
seeded repeatability, common random numbers, per-packet cost."""

import math
import time

import numpy as np
import pytest

from eaob_teleop.network import (BernoulliLoss, Channel, ConstantDelay, GilbertElliottLoss,
                                 NormalDelay, Packet, TraceDelay, UniformDelay)

DT = 1e-3


def _run(ch, n, dt=DT, tail=2.0, probe=None):
    """Send one packet per step for n steps, receive every step, then drain for ``tail`` s.

    Returns the (step, seq) delivery sequence."""
    out = []
    steps = n + int(round(tail / dt))
    for k in range(steps):
        t = round(k * dt, 12)
        if k < n:
            ch.send(Packet(k, t), t)
        for p in ch.receive(t):
            out.append((k, p.seq))
        if probe is not None:
            probe(ch, t, k)
    return out


# ---------------------------------------------------------------- packet
def test_packet_make_copies_and_compares_by_value():
    q = np.array([0.1, 0.2])
    p = Packet.make(3, 0.003, q=q, torque=[1, 2])
    q[0] = 9.0
    assert p["q"].tolist() == [0.1, 0.2] and p.data["torque"].dtype == float
    assert p == Packet(3, 0.003, {"q": np.array([0.1, 0.2]), "torque": np.array([1.0, 2.0])})
    assert p != Packet(3, 0.003, {"q": np.array([0.1, 0.25]), "torque": np.array([1.0, 2.0])})
    assert p != Packet(4, 0.003, p.data)
    with pytest.raises(AttributeError):
        p.seq = 5  # frozen


# ---------------------------------------------------------------- delivery order
def test_constant_delay_delivers_exactly_n_periods_later():
    ch = Channel(ConstantDelay(0.1), rng=0)
    seq = _run(ch, 1000)
    assert len(seq) == 1000
    assert all(step - s == 100 for step, s in seq)     # 0.1 s = 100 periods, despite float rounding
    st = ch.stats
    assert st.delay_min == pytest.approx(0.1) and st.delay_max == pytest.approx(0.1)


def test_fifo_never_reorders_and_stays_within_bounds():
    a, b = 0.04, 0.2
    ch = Channel(UniformDelay(a, b), rng=1, record=True)
    seq = _run(ch, 20000)
    seqs = [s for _, s in seq]
    assert seqs == list(range(20000))
    log = ch.delivery_log()
    assert np.all(np.diff(log["arrival_time"]) >= 0)
    assert log["delay"].min() >= a - 1e-12 and log["delay"].max() <= b + 1e-12
    assert ch.stats.reordered == 0
    # FIFO holding at 1 kHz pushes the delay toward the upper bound (documented):
    assert log["delay"].mean() > 0.18


def test_fifo_arrivals_are_the_running_max_of_the_sampled_ones():
    """Independent answer: with the same seed, the reorder channel's arrivals are the sampled
    t + d (common random numbers); FIFO's are their running maximum."""
    fifo = Channel(UniformDelay(0.04, 0.2), rng=5, record=True)
    free = Channel(UniformDelay(0.04, 0.2), rng=5, reorder=True, record=True)
    _run(fifo, 5000)
    _run(free, 5000)
    lf, lr = fifo.delivery_log(), free.delivery_log()
    raw = np.empty(5000)
    raw[lr["index"]] = lr["arrival_time"]
    held = np.empty(5000)
    held[lf["index"]] = lf["arrival_time"]
    np.testing.assert_array_equal(held, np.maximum.accumulate(raw))


def test_reorder_with_large_jitter_lets_packets_overtake():
    ch = Channel(NormalDelay(0.1, 0.03), reorder=True, rng=2, record=True)
    seq = _run(ch, 10000)
    log = ch.delivery_log()
    # independent count: packet k is overtaken if a later packet arrives before it
    arr = np.empty(10000)
    arr[log["index"]] = log["arrival_time"]
    suffix_min = np.minimum.accumulate(arr[::-1])[::-1]
    overtaken = int(np.sum(arr[:-1] > suffix_min[1:]))
    assert ch.stats.reordered == overtaken
    assert overtaken > 9000           # 30 ms jitter at 1 ms spacing: nearly every packet
    assert sorted(s for _, s in seq) == list(range(10000))
    # delivered in arrival order
    assert np.all(np.diff(log["arrival_time"]) >= 0)
    # small jitter relative to the spacing: few overtakes
    ch2 = Channel(NormalDelay(0.1, 0.0002), reorder=True, rng=2)
    _run(ch2, 10000)
    assert 0 < ch2.stats.reordered < overtaken / 10


def test_equal_arrivals_keep_send_order_when_reordering():
    ch = Channel(TraceDelay([0.0, 0.005], [0.01, 0.0]), reorder=True, rng=0)  # 5 ms delay drop
    for k in range(10):
        ch.send(Packet(k, k * 1e-3))
    got = [p.seq for p in ch.receive(1.0)]
    # packets 0..4 arrive at 0.010..0.014; 5..9 at 0.005..0.009: they overtake all of 0..4
    assert got == [5, 6, 7, 8, 9, 0, 1, 2, 3, 4]
    assert ch.stats.reordered == 5


# ---------------------------------------------------------------- loss and duplicates
def test_bernoulli_loss_rate_through_channel():
    p, n = 0.05, 40000
    ch = Channel(ConstantDelay(0.01), BernoulliLoss(p), rng=3)
    seq = _run(ch, n)
    st = ch.stats
    assert abs(st.dropped / n - p) < 3 * math.sqrt(p * (1 - p) / n)
    assert st.delivered == len(seq) == n - st.dropped
    assert st.loss_rate == st.dropped / n


def test_gilbert_elliott_through_channel_is_bursty():
    ch = Channel(ConstantDelay(0.0), GilbertElliottLoss(0.01, 0.1), rng=4)
    seq = _run(ch, 50000, tail=0.0)
    got = np.zeros(50000, dtype=bool)
    got[[s for _, s in seq]] = True
    lost = ~got
    x = np.diff(np.concatenate([[0], lost.astype(int), [0]]))
    bursts = np.flatnonzero(x == -1) - np.flatnonzero(x == 1)
    assert bursts.mean() == pytest.approx(10.0, rel=0.2)       # 1 / p_bg
    assert lost.mean() == pytest.approx(0.01 / 0.11, rel=0.2)


def test_duplicates_delivered_twice_and_counted():
    n, p = 20000, 0.1
    ch = Channel(UniformDelay(0.01, 0.05), duplicate_prob=p, rng=6)
    seq = _run(ch, n)
    st = ch.stats
    assert abs(st.duplicated - n * p) < 3 * math.sqrt(n * p * (1 - p))
    counts = np.bincount([s for _, s in seq], minlength=n)
    assert set(np.unique(counts)) == {1, 2}
    assert int(np.sum(counts == 2)) == st.duplicated
    assert st.delivered == n + st.duplicated and st.delivered_unique == n
    # FIFO still holds with the copies: delivered seqs never decrease
    seqs = [s for _, s in seq]
    assert all(x <= y for x, y in zip(seqs, seqs[1:]))


def test_duplicate_may_arrive_first_when_reordering():
    ch = Channel(UniformDelay(0.0, 0.5), duplicate_prob=1.0, reorder=True, rng=7, record=True)
    _run(ch, 2000)
    st = ch.stats
    assert st.duplicated == 2000 and st.delivered == 4000 and st.delivered_unique == 2000
    assert st.in_flight == 0 and st.queued == 0


# ---------------------------------------------------------------- latest() and age
def test_latest_is_the_highest_seq_delivered_with_its_age():
    ch = Channel(NormalDelay(0.08, 0.03), BernoulliLoss(0.1), duplicate_prob=0.05,
                 reorder=True, rng=8)
    best = None
    checked = 0
    p, age = ch.latest(0.0)
    assert p is None and age == math.inf
    for k in range(6000):
        t = round(k * DT, 12)
        if k < 5000:
            ch.send(Packet(k, t), t)
        for q in ch.receive(t):
            if best is None or q.seq > best.seq:
                best = q
        p, age = ch.latest(t)
        if best is None:
            assert p is None
            continue
        assert p is best and age == t - best.send_time
        checked += 1
    assert checked > 5000


def test_latest_delivers_and_receive_still_returns_it():
    ch = Channel(ConstantDelay(0.01), rng=0)
    ch.send(Packet(0, 0.0))
    ch.send(Packet(1, 0.001))
    p, age = ch.latest(0.0105)
    assert p.seq == 0 and age == pytest.approx(0.0105)
    assert [q.seq for q in ch.receive(0.0105)] == [0]
    assert ch.receive(0.0105) == []
    p, age = ch.latest(0.02)
    assert p.seq == 1 and age == pytest.approx(0.019)
    assert [q.seq for q in ch.receive(0.03)] == [1]


def _analytic_mean_age(a, b, dt, fifo):
    """E[age] of latest() at 1/dt packets per s with i.i.d. uniform [a, b] delays.

    The packet sent j periods ago has arrived with probability p_j = clip((j dt - a)/(b - a)).
    Reordering: the newest arrived is the first j that arrived, P(J > j) = prod_{i<=j} (1 - p_i).
    FIFO: packet j is out only when every older one is, P(J <= j) = prod_{i>=j} p_i."""
    j = np.arange(0, int(round(b / dt)) + 2)
    p = np.clip((j * dt - a) / (b - a), 0.0, 1.0)
    if fifo:
        cdf = np.cumprod(p[::-1])[::-1]                 # P(J <= j)
    else:
        cdf = 1.0 - np.cumprod(1.0 - p)
    pmf = np.diff(np.concatenate([[0.0], cdf]))
    return float(np.sum(pmf * j * dt))


def test_latest_age_under_fifo_and_reorder_uniform():
    """The staleness a law sees at 1 kHz with uniform [0.04, 0.2] s: FIFO holds the newest packet
    near the upper bound, reordering delivers young packets near the lower one; both mean ages
    match the order-statistics answer."""
    a, b = 0.04, 0.2
    ages = {}
    for reorder in (False, True):
        ch = Channel(UniformDelay(a, b), reorder=reorder, rng=9)
        out = []
        for k in range(20000):
            t = round(k * DT, 12)
            ch.send(Packet(k, t), t)
            _, age = ch.latest(t)
            if k > 500:
                out.append(age)
        ages[reorder] = np.array(out)
    for x in ages.values():
        assert x.min() >= a - 1e-9 and x.max() <= b + 1e-9
    fifo, free = _analytic_mean_age(a, b, DT, True), _analytic_mean_age(a, b, DT, False)
    assert fifo == pytest.approx(0.1855, abs=1e-3) and free == pytest.approx(0.0555, abs=1e-3)
    assert ages[False].mean() == pytest.approx(fifo, abs=1.5e-3)
    assert ages[True].mean() == pytest.approx(free, abs=1.5e-3)


# ---------------------------------------------------------------- counters
def test_stats_add_up_at_every_step():
    ch = Channel(UniformDelay(0.0, 0.3), GilbertElliottLoss(0.02, 0.3, 0.01, 0.8),
                 duplicate_prob=0.2, reorder=True, rng=10, record=True)
    seen = []

    def probe(ch, t, k):
        if k % 97 == 0:
            st = ch.stats
            assert st.sent == st.delivered_unique + st.dropped + st.in_flight
            assert st.queued == st.in_flight + st.delivered_unique + st.duplicated - st.delivered
            seen.append(st.in_flight)

    _run(ch, 10000, probe=probe)
    assert max(seen) > 100                    # the check ran with packets in flight
    st = ch.stats
    assert st.in_flight == 0 and st.queued == 0 and st.sent == 10000
    log = ch.delivery_log()
    assert log["delay"].size == st.delivered
    assert st.delay_min == log["delay"].min() and st.delay_max == log["delay"].max()
    assert st.delay_mean == pytest.approx(log["delay"].mean(), rel=1e-12)
    assert st.delay_last == log["delay"][-1]
    d = st.as_dict()
    assert d["sent"] == 10000 and d["loss_rate"] == st.dropped / 10000
    assert set(d) >= {"sent", "delivered", "dropped", "duplicated", "delay_min", "delay_mean",
                      "delay_max", "delay_last"}


def test_stats_before_any_delivery():
    st = Channel(ConstantDelay(1.0), rng=0).stats
    assert st.delivered == 0 and st.delay_mean is None and st.delay_last is None
    assert st.as_dict()["loss_rate"] == 0.0


# ---------------------------------------------------------------- repeatability
def _noisy(seed):
    return Channel(NormalDelay(0.1, 0.04), BernoulliLoss(0.05), duplicate_prob=0.05,
                   reorder=True, rng=seed)


def test_same_seed_same_delivery_sequence_other_seed_differs():
    a = _run(_noisy(42), 5000)
    b = _run(_noisy(42), 5000)
    c = _run(_noisy(43), 5000)
    assert a == b
    assert a != c
    g = _run(_noisy(np.random.default_rng(42)), 5000)   # a Generator seeded alike
    assert g == a


def test_loss_does_not_change_the_other_packets_delays():
    """Common random numbers: the k-th packet's delay depends on the seed and k only."""
    clean = Channel(UniformDelay(0.04, 0.2), reorder=True, rng=12, record=True)
    lossy = Channel(UniformDelay(0.04, 0.2), BernoulliLoss(0.3), duplicate_prob=0.1,
                    reorder=True, rng=12, record=True)
    _run(clean, 3000)
    _run(lossy, 3000)
    lc, ll = clean.delivery_log(), lossy.delivery_log()
    by_index = dict(zip(lc["index"].tolist(), lc["delay"].tolist()))
    first = {}
    for i, d in zip(ll["index"].tolist(), ll["delay"].tolist()):
        first.setdefault(i, d)            # the original (duplicates have their own delay)
    same = sum(by_index[i] == d for i, d in first.items())
    assert len(first) > 1800 and same >= len(first) - lossy.stats.duplicated


def test_model_objects_are_not_consumed_by_the_channel():
    m = UniformDelay(0.0, 1.0, rng=0)
    before = [m.sample(0.0) for _ in range(3)]
    ch1 = Channel(m, rng=1)
    ch2 = Channel(m, rng=1)
    assert _run(ch1, 200) == _run(ch2, 200)
    again = UniformDelay(0.0, 1.0, rng=0)
    assert [again.sample(0.0) for _ in range(3)] == before
    assert ch1.delay_model is not m and ch1.delay_bounds == (0.0, 1.0)


def test_next_arrival_and_send_return_value():
    ch = Channel(ConstantDelay(0.05), BernoulliLoss(1.0), rng=0)
    assert ch.send(Packet(0, 0.0)) is False and ch.next_arrival() is None
    ch = Channel(ConstantDelay(0.05), rng=0)
    assert ch.send(Packet(0, 0.0), 0.01) is True
    assert ch.next_arrival() == pytest.approx(0.06)   # delay from the channel-side send time t
    assert ch.receive(0.0599) == [] and len(ch.receive(0.06)) == 1


def test_delivery_log_requires_record():
    with pytest.raises(RuntimeError):
        Channel(ConstantDelay(0.0), rng=0).delivery_log()


# ---------------------------------------------------------------- cost
@pytest.mark.parametrize("reorder", [False, True])
def test_cost_of_a_60_s_bilateral_run(reorder):
    """1 kHz, 60 s, both ways: 120 000 packets, each sent and then polled every period."""
    fwd = Channel(UniformDelay(0.04, 0.2), BernoulliLoss(0.01), reorder=reorder, rng=0)
    bwd = Channel(UniformDelay(0.04, 0.2), BernoulliLoss(0.01), reorder=reorder, rng=1)
    pm, ps = Packet(0, 0.0), Packet(0, 0.0)
    t0 = time.perf_counter()
    for k in range(60000):
        t = k * DT
        fwd.send(pm, t)
        bwd.send(ps, t)
        fwd.receive(t)
        bwd.receive(t)
        fwd.latest(t)
        bwd.latest(t)
    wall = time.perf_counter() - t0
    assert fwd.stats.sent + bwd.stats.sent == 120000
    # measured ~1.3 us (FIFO) / ~1.7 us (heap) per send + receive + latest; 20x margin for CI
    assert wall < 3.0, f"{wall:.2f} s for 120 000 packets"
