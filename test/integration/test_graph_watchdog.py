"""Issue 4 section 7 through the graph: killing the slave controller trips the slave device's
watchdog within its timeout (sample time); the e-stop then latches zero torque.

The lockstep graph of test_graph_lockstep (all nodes in one process, one executor); "killing"
the controller = removing and destroying its node mid-run, so it never answers again.
"""

import numpy as np
import rclpy
from sensor_msgs.msg import JointState
from std_srvs.srv import Trigger

from test_graph_lockstep import Graph

DT = 1e-3


def test_dead_controller_trips_the_watchdog_and_the_estop_latches(tmp_path):
    g = Graph(tmp_path, lockstep_timeout_s=0.05)
    h = rclpy.create_node("harness", context=g.ctx)
    g.ex.add_node(h)
    torques: list[JointState] = []
    h.create_subscription(JointState, "/slave/hw/torque", torques.append, 100)
    dev, sim = g.device["slave"], g.sim
    try:
        g.spin_until(lambda: (g.recorder._discover() or True) and sim.k >= 100, 30.0, "step 100")
        assert not dev.safety.watchdog.is_tripped
        t_kill = sim.counts["lockstep_timeouts_slave"]   # a loaded host may have had a few already
        ctrl = g.controller.pop("slave")
        g.ex.remove_node(ctrl)
        g.nodes.remove(ctrl)
        ctrl.destroy_node()
        k_kill = sim.k
        g.spin_until(lambda: dev.safety.watchdog.is_tripped, 30.0, "the watchdog to trip")
        k_trip = sim.k
        timeout = dev.safety.watchdog.timeout_s
        # tripped within its timeout of sample time (+1 sample for the step in flight)
        print(f"controller killed at step {k_kill}, watchdog tripped at step {k_trip} "
              f"({(k_trip - k_kill) * DT * 1e3:.0f} ms of sample time, timeout {timeout * 1e3:.0f} ms)")
        assert (k_trip - k_kill) * DT <= timeout + DT + 1e-12, (k_kill, k_trip)
        assert dev.safety.counts.watchdog_trips == 1
        # from the trip on the device answers every sample itself: no more lockstep timeouts
        t_before = sim.counts["lockstep_timeouts_slave"]
        # at most one timeout per step between the kill and the trip (sample counts, not wall time)
        assert 1 <= t_before - t_kill <= (k_trip - k_kill) + 2
        g.spin_until(lambda: sim.k >= k_trip + 50, 30.0, "50 more steps")
        assert sim.counts["lockstep_timeouts_slave"] == t_before
        # (the master's timeouts are not asserted: with a 50 ms wall timeout a loaded host can
        # miss one; the keystone test asserts zero with a generous timeout)
        # e-stop: latched zero torque on every later sample, ready False
        fut = h.create_client(Trigger, "/slave/device/estop").call_async(Trigger.Request())
        g.spin_until(fut.done, 10.0, "the e-stop service")
        assert fut.result().success
        k_stop = sim.k
        n_before = len(torques)
        g.spin_until(lambda: sim.k >= k_stop + 100 or sim.finished, 30.0, "100 steps under e-stop")
        after = [m for m in torques[n_before:]
                 if m.header.stamp.sec * 10**9 + m.header.stamp.nanosec > (k_stop + 1) * 10**6]
        assert len(after) >= 90
        assert np.all(np.array([m.effort for m in after]) == 0.0)
        assert dev.safety.estopped and not dev.safety.ready
    finally:
        h.destroy_node()
        g.close()
