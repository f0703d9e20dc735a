"""The hardened gates of eaob_teleop.safety: stamps against the clock in both directions, physical
bounds, packet sessions, hardware maxima, the e-stop that always acts and the hand-back slew."""

import math

import numpy as np
import pytest

from eaob_teleop.models import make_model
from eaob_teleop.safety import (MAX_EPOCH, PERIOD_WINDOW, DeviceSafety, HardwareLimits, InputGate, PacketGate,
                                PhysicalBounds, make_seq, session_epoch, split_seq)

MS = 1_000_000


# --- InputGate ---------------------------------------------------------------------------------


def _gate(**kw):
    return InputGate({"position": 2}, max_gap_s=math.inf, future_tolerance_s=0.005,
                     max_age_s=0.05, **kw)


def test_a_future_stamp_is_rejected_and_cannot_lock_the_gate():
    g = _gate()
    now = 1000 * MS
    assert g.check(now, now, position=[0, 0])[0]
    for future in (10**15, 50 * MS, 6 * MS):          # +1e6 s, +50 ms, just past the tolerance
        assert g.check(now + future, now, position=[0, 0]) == (False, None)
    assert g.rejected.future == 3 and "ahead of the clock" in g.rejected.last_reason
    assert g.last_stamp_ns == now                     # never remembered
    assert g.check(now + MS, now + MS, position=[0, 0])[0]        # the next genuine one passes
    assert g.check(now + 7 * MS, now + MS, position=[0, 0])[0] is False
    assert g.check(now + 6 * MS, now + MS, position=[0, 0])[0]    # within the tolerance: taken
    # ... and the newest stamp is then at most clock + tolerance: genuine samples resume as
    # soon as the clock passes it
    assert g.check(now + 6 * MS, now + 6 * MS, position=[0, 0])[0] is False   # duplicate
    assert g.check(now + 7 * MS, now + 7 * MS, position=[0, 0])[0]


def test_a_stale_stamp_is_rejected():
    g = _gate()
    now = 1000 * MS
    assert g.check(now - 51 * MS, now, position=[0, 0]) == (False, None)
    assert g.rejected.stale == 1 and g.last_stamp_ns is None
    assert g.check(now - 50 * MS, now, position=[0, 0])[0]        # exactly the max age: taken


def test_bounds_name_the_field_index_and_value():
    g = InputGate({"position": 2, "effort": 2}, bounds={"position": (np.array([-1.0, -2.0]),
                                                                      np.array([1.0, 2.0])),
                                                        "effort": (-5.0, 5.0)})
    assert g.check(1, position=[0.5, 2.5], effort=[0, 0]) == (False, None)
    assert g.rejected.bound == 1 and g.rejected.last_reason == "bound: position[1] = 2.5 outside [-2, 2]"
    assert g.check(1, position=[0.5, 1.5], effort=[1e300, 0])[0] is False
    assert "effort[0] = 1e+300" in g.rejected.last_reason
    assert g.check(1, position=[0.5, 1.5], effort=[0, math.nan])[0] is False
    assert g.rejected.non_finite == 1 and "effort[1]" in g.rejected.last_reason
    assert g.check(1, position=[0.5, 1.5], effort=[-5, 5])[0]
    assert g.rejected.total == 3


def test_physical_bounds_from_the_model():
    model = make_model("phantom_omni_2dof")
    b = PhysicalBounds.for_model(model, position_margin=0.5, max_velocity=10.0)
    lo, hi = model.joint_limits()
    np.testing.assert_array_equal(b.q_lo, lo - 0.5)
    np.testing.assert_array_equal(b.q_hi, hi + 0.5)
    assert b.interval("velocity")[1].tolist() == [10.0, 10.0]
    assert set(b.fields({"position": "position", "te": "torque"})) == {"position", "te"}
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match="max_velocity"):
            PhysicalBounds.for_model(model, max_velocity=bad)


# --- PacketGate --------------------------------------------------------------------------------


def _pgate(**kw):
    return PacketGate({"position": 1}, {"position": (-3.0, 3.0)}, period_s=1e-3, **kw)


def test_seq_layout_keeps_lockstep_counters_and_fits_int64():
    assert make_seq(0, 17) == 17 and split_seq(make_seq(123, 45)) == (123, 45)
    assert session_epoch(0) == 0 and session_epoch(260 * MS) == 260
    assert make_seq(MAX_EPOCH, 2**32 - 1) < 2**63
    assert session_epoch(1_766_000_000_000 * MS) <= MAX_EPOCH          # a wall clock in ms


def test_packets_in_order_are_accepted_and_duplicates_or_replays_rejected():
    g = _pgate()
    now = 500 * MS
    for k in range(5):
        assert g.check(now, make_seq(0, k), k * MS, position=[0.1])
    assert not g.check(now, make_seq(0, 4), 4 * MS, position=[0.1])     # duplicate
    assert not g.check(now, make_seq(0, 2), 2 * MS, position=[0.1])     # replayed
    assert g.rejected.out_of_order == 2 and g.accepted == 5 and g.sessions == 0


def test_a_wild_seq_is_rejected_and_cannot_lock_out_the_sender():
    g = _pgate()
    now = 100 * MS
    assert g.check(now, make_seq(0, 0), 0, position=[0.0])
    assert not g.check(now, 2**64 - 1, MS, position=[0.0])               # no valid epoch
    assert not g.check(now, make_seq(0, 2**32 - 1), MS, position=[0.0])  # counter jump
    assert g.rejected_seq == 2
    assert g.check(now, make_seq(0, 1), MS, position=[0.0])             # the real sender goes on
    # a stranger's plausible packet of another epoch is taken once (no authentication here:
    # that is the HMAC's job) but the real sender's next packet is taken again: no lock-out
    assert g.check(now, make_seq(77, 0), 2 * MS, position=[0.0])
    assert g.check(now, make_seq(0, 3), 3 * MS, position=[0.0]) and g.sessions == 2


def test_a_future_send_stamp_is_rejected_and_a_restarted_sender_accepted_at_once():
    g = _pgate()
    assert g.check(10 * MS, make_seq(0, 10), 10 * MS, position=[0.0])
    assert not g.check(10 * MS, make_seq(0, 11), 10**15, position=[0.0])
    assert g.rejected.future == 1
    # the sender restarts at 260 ms: a new epoch, its counter from 0: accepted, counted
    assert g.check(261 * MS, make_seq(260, 0), 260 * MS, position=[0.0])
    assert g.sessions == 1 and g.epoch == 260
    # two starts in the same millisecond (same epoch, counter back to 0): still a restart
    assert g.check(300 * MS, make_seq(260, 0), 300 * MS, position=[0.0]) and g.sessions == 2
    assert not g.check(300 * MS, make_seq(260, 1), 300 * MS, position=[9.0])   # bound
    assert g.rejected.bound == 1


# --- DeviceSafety ------------------------------------------------------------------------------


def _device(**kw):
    hw = HardwareLimits.make(2, [2.0, 2.0], [1.0, 1.0], 0.1, -3.0, 3.0)
    args = dict(n=2, limits=[1.0, 0.5], watchdog_timeout_s=0.005, damping=[0.5, 0.5],
                hardware=hw, max_command_age_s=0.01, max_sample_age_s=0.1, resume_ramp_s=0.5)
    args.update(kw)
    return DeviceSafety(**args)


def test_run_time_limits_are_bounded_by_the_hardware():
    d = _device()
    for name, bad in (("torque_limits", [1e9, 1e9]), ("torque_limits", [math.inf, 1.0]),
                      ("damping", [1e9, 0.0]), ("watchdog_timeout_s", 60.0)):
        assert "hardware maximum" in d.limits_problem(name, bad)
    assert d.limits_problem("torque_limits", [2.0, 0.1]) is None
    with pytest.raises(ValueError, match="max_torque_limits"):
        d.set_torque_limits([2.5, 1.0])
    with pytest.raises(ValueError, match="exceeds the hardware maximum"):
        _device(damping=[5.0, 0.0])
    with pytest.raises(ValueError, match="max_torque_limits"):
        HardwareLimits.make(2, math.inf, 1.0, 0.1)


def test_one_future_command_does_not_disable_the_device():
    d = _device()
    assert d.encoder(0.0, [0.0, 0.0], 0.0) == (True, None)
    assert d.command(1e6, [0.3, -0.3], 0.0) is None                      # +1e6 s
    assert d.command(0.05, [0.3, -0.3], 0.0) is None                     # +50 ms
    assert d.counts.commands_rejected_future == 2
    for k in range(1, 20):                          # genuine commands are applied, no trip
        t = k * 1e-3
        assert d.encoder(t, [0.0, 0.0], t) == (True, None)
        np.testing.assert_array_equal(d.command(t, [0.2, 0.1], t), [0.2, 0.1])
    assert d.counts.watchdog_trips == 0


def test_one_future_encoder_sample_does_not_blind_the_device():
    d = _device()
    d.encoder(0.0, [0.0, 0.0], 0.0)
    assert d.encoder(1e6, [0.0, 0.0], 0.0) == (False, None)
    assert d.counts.encoder_rejected_future == 1
    for k in range(1, 12):                          # no commands: the watchdog trips on samples
        t = k * 1e-3
        ok, tau = d.encoder(t, [0.001 * k, 0.0], t)
        assert ok
    assert d.watchdog.is_tripped and tau is not None
    np.testing.assert_allclose(tau, [-0.5 * 1.0, 0.0])                  # -B qd, qd = 1 rad/s


def test_the_watchdog_runs_on_the_device_clock_whatever_the_stamps():
    d = _device(max_command_age_s=None, future_tolerance_s=None)   # even with the stamp checks off
    d.encoder(0.0, [0.0, 0.0], 0.0)
    d.command(1e6, [0.3, 0.3], 0.0)                  # a far-future stamp, accepted without checks
    _, tau = d.encoder(0.001, [0.0, 0.0], 0.001)
    for k in range(2, 10):
        ok, tau = d.encoder(k * 1e-3, [0.0, 0.0], k * 1e-3)
    assert d.watchdog.is_tripped and d.counts.watchdog_trips == 1     # 5 ms after the arrival
    np.testing.assert_array_equal(tau, [0.0, 0.0])


def test_stale_commands_are_rejected_so_the_watchdog_takes_over():
    d = _device()
    d.encoder(0.0, [0.0, 0.0], 0.0)
    assert d.command(0.0, [0.2, 0.2], 0.011) is None                   # 11 ms old > 10 ms
    assert d.counts.commands_rejected_stale == 1


def test_a_late_answer_is_absent_the_safe_torque_at_once_then_handed_back():
    """The controller's next command, too old to apply, is not held for the watchdog's timeout
    (5 ms here): the very next sample gets the safe torque -B qd, every sample after it too
    until a valid command arrives, which is then slewed in from the safe torque; counted."""
    d = _device()
    d.encoder(0.0, [0.0, 0.0], 0.0)
    np.testing.assert_array_equal(d.command(0.0, [0.4, 0.4], 0.0), [0.4, 0.4])
    d.encoder(0.001, [0.001, 0.0], 0.001)                               # qd = [1, 0] rad/s
    assert d.command(0.001, [0.4, 0.4], 0.0125) is None                 # 11.5 ms old
    assert d.counts.commands_absent == 1 and d.watchdog.is_tripped
    ok, tau = d.encoder(0.002, [0.002, 0.0], 0.0021)                   # 1.1 ms after the last command
    assert ok
    np.testing.assert_allclose(tau, [-0.5, 0.0])                        # -B qd, not the held 0.4
    ok, tau = d.encoder(0.003, [0.003, 0.0], 0.0031)
    np.testing.assert_allclose(tau, [-0.5, 0.0])
    # fresh again: its sample was served by the safe torque (one output per stamp), but it
    # clears the trip; the next sample's command is slewed in from the safe torque
    assert d.command(0.003, [0.4, 0.4], 0.0032) is None and not d.watchdog.is_tripped
    assert d.encoder(0.004, [0.004, 0.0], 0.0041) == (True, None)
    np.testing.assert_allclose(d.command(0.004, [0.4, 0.4], 0.0042), [-0.5 + 0.002, 0.001])
    assert d.resuming and d.counts.watchdog_trips == 1 and d.counts.slewed == 1


def test_the_stale_age_in_control_periods_follows_the_sample_rate():
    """max_command_age_s None, command_age_periods 3: the age limit is 3 x the smallest encoder
    interval (4 ms samples: 12 ms), so the same rule holds at 250 Hz and at 1 kHz."""
    d = _device(max_command_age_s=None, command_age_periods=3.0)
    d.encoder(0.0, [0.0, 0.0], 0.0)
    assert d.command(0.0, [0.1, 0.1], 1.0) is not None      # no period known yet: no age check
    for k in range(1, 4):
        d.encoder(k * 0.004, [0.0, 0.0], k * 0.004)
    assert d.period_s == pytest.approx(0.004)
    assert d.command(0.012, [0.1, 0.1], 0.0235) is not None      # 11.5 ms < 12 ms
    d.encoder(0.016, [0.0, 0.0], 0.016)
    assert d.command(0.016, [0.1, 0.1], 0.0285) is None          # 12.5 ms: stale, absent
    assert d.counts.commands_rejected_stale == 1 and d.counts.commands_absent == 1
    d.encoder(0.017, [0.0, 0.0], 0.017)                          # a 1 ms interval: 3 ms from now on
    assert d.period_s == pytest.approx(0.001)
    d.encoder(0.018, [0.0, 0.0], 0.018)
    assert d.command(0.018, [0.1, 0.1], 0.0215) is None          # 3.5 ms > 3 ms
    assert d.counts.commands_rejected_stale == 2
    # one odd interval (a stamp 0.1 ms after the last) is forgotten after PERIOD_WINDOW samples
    d.encoder(0.0181, [0.0, 0.0], 0.0181)
    assert d.period_s == pytest.approx(1e-4)
    for k in range(1, PERIOD_WINDOW + 1):
        d.encoder(0.0181 + k * 0.001, [0.0, 0.0], 0.0181 + k * 0.001)
    assert d.period_s == pytest.approx(0.001)
    with pytest.raises(ValueError, match="command_age_periods"):
        _device(max_command_age_s=None, command_age_periods=0.0)


def test_what_anyone_can_send_is_ignored_not_absent():
    """A stranger's messages (NaN, wrong size, beyond the maximum, a future stamp, an old stamp
    while the controller keeps up) are rejected but cannot interrupt the genuine commands."""
    d = _device()
    d.encoder(0.0, [0.0, 0.0], 0.0)
    np.testing.assert_array_equal(d.command(0.0, [0.2, 0.1], 0.0), [0.2, 0.1])
    for k in range(1, 12):
        t = k * 1e-3
        d.encoder(t, [0.0, 0.0], t)
        for stamp, effort in ((t, [math.nan, 0.0]), (t, [0.1]), (t, [3.0, 0.0]), (t + 1.0, [0.1, 0.1]),
                              (t - 0.011, [0.1, 0.1])):
            assert d.command(stamp, effort, t) is None
        np.testing.assert_array_equal(d.command(t, [0.2, 0.1], t), [0.2, 0.1])
    c = d.counts
    assert c.commands_rejected_stale == 11 and c.commands_rejected_bound == 11
    assert c.commands_absent == 0 and c.watchdog_trips == 0 and c.safe_outputs == 0


def test_estop_always_emits_zero_at_once_and_for_every_sample():
    d = _device()
    d.encoder(0.0, [0.0, 0.0], 0.0)
    np.testing.assert_array_equal(d.command(0.0, [0.3, 0.3], 0.0), [0.3, 0.3])
    d.command(1e6, [0.3, 0.3], 0.0)                                     # a future stamp first
    t, tau = d.estop(0.0005)                       # this sample was served: stamped now
    assert t == 0.0005 and np.all(tau == 0.0)
    for k in range(1, 6):
        t = k * 1e-3
        ok, tau = d.encoder(t, [0.0, 0.0], t)
        np.testing.assert_array_equal(tau, [0.0, 0.0])
        assert d.command(t, [0.3, 0.3], t) is None
    ok, tau = d.encoder(1e6, [0.0, 0.0], 0.006)    # even a rejected sample gets a zero torque
    assert not ok and np.all(tau == 0.0)
    ok, tau = d.encoder(0.007, [math.nan, 0.0], 0.007)
    assert not ok and np.all(tau == 0.0)
    assert d.counts.commands_blocked_estop == 5


def test_a_starved_chain_gets_zero_torque_on_its_stale_samples():
    """Every sample arriving too old (> max_sample_age_s 0.1 s: the device's own input lags, as
    under a CPU hog) and no valid command for the watchdog's timeout: each stale sample gets a zero
    torque (the hog test once saw a second of 3 samples, all stale, and no torque); while commands
    are fresh a stale sample gets nothing (the controller's command stands)."""
    d = _device()
    d.encoder(0.0, [0.1, 0.0], 0.0)
    np.testing.assert_array_equal(d.command(0.0, [0.3, 0.3], 0.0), [0.3, 0.3])
    for k, now in enumerate((0.2, 0.5, 0.9)):                  # 3 samples in a second, 150 ms old
        ok, tau = d.encoder(now - 0.15, [0.1, 0.0], now)
        assert not ok and tau is not None and np.all(tau == 0.0), (k, tau)
    assert d.counts.stale_safe_outputs == 3 and d.counts.encoder_rejected_stale == 3
    d = _device()
    d.encoder(0.0, [0.1, 0.0], 0.0)
    d.command(0.0, [0.3, 0.3], 0.0)
    d.encoder(0.001, [0.1, 0.0], 0.001)
    d.command(0.001, [0.3, 0.3], 0.0012)
    assert d.encoder(0.0013 - 0.15, [0.1, 0.0], 0.0013) == (False, None)   # commands fresh
    assert d.counts.stale_safe_outputs == 0


def test_the_hand_back_after_a_trip_is_slew_limited():
    d = _device()
    dt = 1e-3
    d.encoder(0.0, [0.0, 0.0], 0.0)
    d.command(0.0, [0.0, 0.0], 0.0)
    for k in range(1, 10):                          # the controller is gone: trip at 6 ms
        d.encoder(k * dt, [0.0, 0.0], k * dt)
    assert d.watchdog.is_tripped
    outs = []
    for k in range(10, 600):                        # it is back, asking for the full limit
        t = k * dt
        d.encoder(t, [0.0, 0.0], t)
        outs.append(d.command(t, [1.0, -0.5], t))
    assert outs[0] is None                          # 10 ms was served by the safe torque
    outs = np.array(outs[1:])
    steps = np.abs(np.diff(np.vstack([[0.0, 0.0], outs]), axis=0))
    # at most the limit per resume_ramp_s: 1.0 * 1 ms / 0.5 s = 2 mN m per sample on joint 1
    assert np.all(steps[:, 0] <= 1.0 * dt / 0.5 + 1e-12) and np.all(steps[:, 1] <= 0.5 * dt / 0.5 + 1e-12)
    k_caught = int(np.flatnonzero(outs[:, 0] == 1.0)[0])
    assert 495 <= k_caught <= 505 and not d.resuming     # resume_ramp_s = 0.5 s to a full limit
    np.testing.assert_array_equal(outs[-1], [1.0, -0.5])
    assert d.counts.slewed >= 495


def test_encoder_samples_outside_the_hardware_range_are_rejected():
    d = _device()
    assert d.encoder(0.0, [3.5, 0.0], 0.0) == (False, None)
    assert d.encoder(0.0, [1e300, 0.0], 0.0) == (False, None)
    assert d.counts.encoder_rejected_bound == 2 and "hardware range" in d.last_reason
    assert d.command(0.0, [2.5, 0.0], 0.0) is None                     # beyond the hardware max
    assert d.counts.commands_rejected_bound == 1
