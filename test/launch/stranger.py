"""A stranger on the ROS domain (for test_hosts.py): run inside a host's namespace, it follows
/clock and publishes plausible forgeries at every 10th tick until killed (not every tick: a
flood would push genuine packets out of the receivers' keep-last queues, a denial of service
the codes cannot stop, and the test is about who may move a device): a torque command [0.9, -0.9]
N m on /slave/torque_cmd stamped with the current sim time (unsigned), on /slave/inbound an
unsigned packet and one signed with a wrong key (each with a seq newer than the master's last
and the current stamp), and a replay of a packet the relay delivered earlier. It writes what it sent, per kind, as JSON
to the file given as its argument at every forgery (the test reads that, whatever the end of the
process: a SIGINT under load can take long) and prints it at the end."""

from __future__ import annotations

import json
import sys

import rclpy
from rosgraph_msgs.msg import Clock
from sensor_msgs.msg import JointState

from eaob_teleop.network.auth import packet_mac
from eaob_teleop_msgs.msg import TeleopPacket

WRONG_KEY = b"the-strangers-own-key-0123456789"


def main() -> int:
    rclpy.init()
    node = rclpy.create_node("stranger")
    cmd = node.create_publisher(JointState, "/slave/torque_cmd", 10)
    inbound = node.create_publisher(TeleopPacket, "/slave/inbound", 10)
    seen = {"outbound": None, "delivered": []}
    node.create_subscription(TeleopPacket, "/master/outbound", lambda m: seen.__setitem__("outbound", m), 10)
    node.create_subscription(TeleopPacket, "/slave/inbound",
                             lambda m: m.header.frame_id == "master" and m.mac and seen["delivered"].append(m), 100)
    sent = {"torque_cmd": 0, "unsigned_packet": 0, "wrong_key_packet": 0, "replay": 0}
    out = sys.argv[1] if len(sys.argv) > 1 else None

    def note() -> None:
        if out:
            with open(out + ".tmp", "w") as fh:
                json.dump(sent, fh)
            import os
            os.replace(out + ".tmp", out)

    def on_clock(c: Clock) -> None:
        ns = c.clock.sec * 1_000_000_000 + c.clock.nanosec
        if (ns // 1_000_000) % 10:
            return
        m = JointState(name=["joint1", "joint3"], effort=[0.9, -0.9])
        m.header.stamp = c.clock
        cmd.publish(m)
        sent["torque_cmd"] += 1
        last = seen["outbound"]
        if last is None:
            note()
            return
        for kind in ("unsigned_packet", "wrong_key_packet"):
            p = TeleopPacket(seq=last.seq + 1000, position=[0.3, 0.3], velocity=[0.0, 0.0],
                             acceleration=[0.0, 0.0], torque=[0.0, 0.0])
            p.header.stamp = p.send_stamp = c.clock
            p.header.frame_id = "master"
            if kind == "wrong_key_packet":
                p.mac = packet_mac(WRONG_KEY, "master", p.seq, ns, p.position, p.velocity, p.acceleration, p.torque)
            inbound.publish(p)
            sent[kind] += 1
        if len(seen["delivered"]) > 20:
            inbound.publish(seen["delivered"][len(seen["delivered"]) // 2])
            sent["replay"] += 1
        note()

    node.create_subscription(Clock, "/clock", on_clock, 10)
    try:
        rclpy.spin(node)
    except KeyboardInterrupt:
        pass
    finally:
        print("stranger sent", " ".join(f"{k}={v}" for k, v in sent.items()), flush=True)
        node.destroy_node()
        rclpy.try_shutdown()
    return 0


if __name__ == "__main__":
    sys.exit(main())
