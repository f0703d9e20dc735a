"""Device safety core: torque limits, watchdog, e-stop latch, damping from encoder differences."""

import math

import numpy as np
import pytest

from eaob_teleop.safety import DeviceSafety, InputGate, TorqueLimiter, Watchdog


def test_limiter_saturates_per_joint_and_counts_clipped_samples():
    lim = TorqueLimiter([1.0, 2.0, math.inf])
    np.testing.assert_array_equal(lim([0.5, -1.5, 100.0]), [0.5, -1.5, 100.0])
    assert lim.clipped == 0
    np.testing.assert_array_equal(lim([3.0, -5.0, -1e9]), [1.0, -2.0, -1e9])
    np.testing.assert_array_equal(lim([-1.0, 2.0, 0.0]), [-1.0, 2.0, 0.0])      # at the limit: kept
    assert lim.clipped == 1
    for bad in ([0.0, 1.0], [-1.0], [math.nan], []):
        with pytest.raises(ValueError, match="torque_limits"):
            TorqueLimiter(bad)


def test_watchdog_idle_until_armed_trips_after_timeout_and_command_clears():
    wd = Watchdog(0.01)
    assert not wd.tripped(100.0)                 # never armed: idle
    wd.arm(1.0)
    assert not wd.tripped(1.01)                  # exactly the timeout: still fine
    assert wd.tripped(1.0101) and wd.trips == 1
    assert wd.tripped(1.02) and wd.trips == 1    # one trip, counted once
    wd.command(1.02)
    assert not wd.tripped(1.025)
    assert wd.tripped(1.031) and wd.trips == 2
    for bad in (0.0, -1.0, math.inf, math.nan):
        with pytest.raises(ValueError, match="watchdog_timeout_s"):
            Watchdog(bad)


def _device(**kw):
    args = dict(n=2, limits=[1.0, 0.5], watchdog_timeout_s=0.005, damping=[2.0, 4.0])
    args.update(kw)
    return DeviceSafety(**args)


def test_commands_within_limits_pass_and_above_are_clipped():
    d = _device()
    assert not d.ready
    assert d.encoder(0.0, [0.0, 0.0]) == (True, None)
    assert d.ready
    np.testing.assert_array_equal(d.command(0.0, [0.3, -0.2]), [0.3, -0.2])
    assert d.encoder(0.001, [0.0, 0.0]) == (True, None)
    np.testing.assert_array_equal(d.command(0.001, [3.0, -0.7]), [1.0, -0.5])
    np.testing.assert_array_equal(d.applied, [1.0, -0.5])
    assert d.counts.clipped == 1 and d.counts.commands_accepted == 2


def test_bad_commands_are_rejected_and_counted():
    d = _device()
    d.encoder(0.0, [0.0, 0.0])
    assert d.command(0.0, [math.nan, 0.0]) is None
    assert d.command(0.0, [math.inf, 0.0]) is None
    assert d.command(0.0, [0.1]) is None
    assert d.command(0.0, [0.1, 0.1, 0.1]) is None
    assert d.command(0.0, None) is None
    np.testing.assert_array_equal(d.command(0.001, [0.1, 0.1]), [0.1, 0.1])
    assert d.command(0.0005, [0.2, 0.2]) is None                    # older stamp
    assert d.command(0.001, [0.2, 0.2]) is None                     # duplicate stamp
    c = d.counts
    assert (c.commands_rejected_non_finite, c.commands_rejected_size, c.commands_rejected_out_of_order) == (2, 3, 2)
    np.testing.assert_array_equal(d.applied, [0.1, 0.1])            # nothing bad reached the device
    assert d.encoder(0.002, [math.nan, 0.0]) == (False, None)
    assert d.encoder(0.002, [0.0]) == (False, None)
    assert d.encoder(0.0, [0.0, 0.0]) == (False, None)              # not newer
    assert d.counts.encoder_rejected == 3


def test_watchdog_gives_zero_torque_plus_finite_difference_damping():
    d = _device()
    dt = 0.001
    v = np.array([0.1, -0.05])                                      # constant joint velocity
    for k in range(4):
        ok, tau = d.encoder(k * dt, v * k * dt)
        assert ok and tau is None
        d.command(k * dt, [0.2, 0.2])
    # commands stop after t = 3 ms; the timeout is 5 ms: the first sample later than 8 ms trips
    outs = {}
    for k in range(4, 12):
        ok, tau = d.encoder(k * dt, v * k * dt)
        outs[k] = tau
    assert all(outs[k] is None for k in range(4, 9))                # 4..8 ms: age <= 5 ms
    for k in range(9, 12):
        np.testing.assert_allclose(outs[k], [-2.0 * 0.1, 0.5 * 0 + 4.0 * 0.05], rtol=1e-9)
    assert d.counts.watchdog_trips == 1
    # damping is limited too
    d2 = _device(damping=[100.0, 100.0])
    d2.encoder(0.0, [0.0, 0.0])
    d2.encoder(0.006, [0.06, -0.06])                                # qd = (10, -10) rad/s
    ok, tau = d2.encoder(0.007, [0.07, -0.07])
    np.testing.assert_array_equal(tau, [-1.0, 0.5])
    # a valid command revives it; a command for the already-served stamp emits nothing
    assert d.command(11 * dt, [0.3, 0.3]) is None
    assert d.resuming
    # the hand-back: from the last (damping) output towards the command by at most
    # torque_limits * dstamp / resume_ramp_s per joint, then the command itself once caught up
    _expect_hand_back(d, 12, lambda k: v * k * dt, [0.3, 0.3], outs[11])
    assert d.counts.watchdog_trips == 1


def test_estop_latches_zero_torque_until_cleared():
    d = _device()
    d.encoder(0.0, [0.0, 0.0])
    d.command(0.0, [0.3, 0.3])
    d.estop()
    d.estop()
    assert d.counts.estops == 1 and not d.ready
    for k in range(1, 20):                                          # long past the watchdog
        t = k * 0.001
        ok, tau = d.encoder(t, [0.001 * k, 0.0])
        np.testing.assert_array_equal(tau, [0.0, 0.0])              # zero, no damping
        assert d.command(t, [0.3, 0.3]) is None
    assert d.counts.commands_blocked_estop == 19
    d.clear_estop()
    assert d.ready and d.resuming
    assert d.encoder(0.020, [0.02, 0.0]) == (True, None)            # watchdog re-armed at 19 ms
    # handed back slew-limited from the zero torque, then the full command
    np.testing.assert_allclose(d.command(0.020, [0.3, 0.3]), [1.0 * 0.001 / 0.5, 0.5 * 0.001 / 0.5],
                               rtol=0, atol=1e-15)
    _expect_hand_back(d, 21, lambda k: [0.001 * k, 0.0], [0.3, 0.3], d.applied.copy(), t_prev=0.020)
    assert d.counts.estops == 1


def _expect_hand_back(d, k0, position_of, cmd, prev, *, dt=0.001, t_prev=None):
    """Encoder + command at k * dt from k0 on: each output is the slew rule's value (from
    ``prev``, the last output), until it meets ``cmd``; then ``cmd`` passes whole."""
    lim, ramp = d.limiter.limits, d.resume_ramp_s
    t_prev = (k0 - 1) * dt if t_prev is None else t_prev
    slewed0 = d.counts.slewed
    for k in range(k0, k0 + 2000):
        t = k * dt
        assert d.encoder(t, position_of(k)) == (True, None)
        out = d.command(t, cmd)
        step = lim * ((t - t_prev) / ramp)
        gap = np.asarray(cmd, dtype=float) - prev
        if np.all(np.abs(gap) <= step):
            np.testing.assert_array_equal(out, cmd)                 # caught up: the command
            assert not d.resuming and d.counts.slewed - slewed0 == k - k0
            np.testing.assert_array_equal(d.command(t + dt, cmd), cmd)   # and from now on
            return
        np.testing.assert_allclose(out, prev + np.clip(gap, -step, step), rtol=0, atol=1e-15)
        assert d.resuming
        prev, t_prev = out, t
    raise AssertionError("the hand-back never caught up")


def test_input_gate_api_unchanged():
    g = InputGate({"position": 2}, max_gap_s=0.1)
    assert g.check(1, position=[0.0, 0.0]) == (True, None)
    assert g.check(1_000_001, position=[0.0, 0.0]) == (True, pytest.approx(1e-3))
    assert g.check(1_000_001, position=[0.0, 0.0]) == (False, None)
    assert g.rejected.out_of_order == 1
