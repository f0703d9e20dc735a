"""``python -m eaob_teleop.nodes.auth_call SERVICE --key-file FILE [--timeout S]``: call a
node's authenticated safety service (eaob_teleop_msgs/srv/AuthTrigger: a device's
``~/clear_estop_auth``, an observer's ``~/reset_auth``) with a request signed by the session key
(network/auth.py ``request_mac`` over the service name and the current wall-clock stamp).
Prints the response; exit 0 if it succeeded, 1 if refused or unanswered, 2 on a usage error.

Why: with an auth_key_file the plain std_srvs/Trigger services refuse, so that a stranger on the
ROS domain cannot release an e-stop; the operator holds the key file and calls this."""

from __future__ import annotations

import argparse
import sys
import time

import rclpy

from ..network.auth import load_key, request_mac


def main(argv: list[str] | None = None) -> int:
    ap = argparse.ArgumentParser(prog="python -m eaob_teleop.nodes.auth_call", description=__doc__.split("\n\n")[0])
    ap.add_argument("service", help="fully qualified, e.g. /slave/device/clear_estop_auth")
    ap.add_argument("--key-file", required=True, help="the session key file (auth_key_file of the nodes)")
    ap.add_argument("--timeout", type=float, default=10.0)
    a = ap.parse_args(argv)
    try:
        key, warnings = load_key(a.key_file)
    except ValueError as exc:
        print(f"auth_call: {exc}", file=sys.stderr)
        return 2
    for w in warnings:
        print(f"auth_call: warning: {w}", file=sys.stderr)
    from eaob_teleop_msgs.srv import AuthTrigger

    rclpy.init(args=[])
    node = rclpy.create_node("_auth_call")
    try:
        client = node.create_client(AuthTrigger, a.service)
        if not client.wait_for_service(timeout_sec=a.timeout):
            print(f"auth_call: {a.service} not available within {a.timeout:g} s", file=sys.stderr)
            return 1
        now = time.time_ns()
        req = AuthTrigger.Request()
        req.stamp.sec, req.stamp.nanosec = divmod(now, 1_000_000_000)
        req.mac = request_mac(key, a.service, now)
        future = client.call_async(req)
        rclpy.spin_until_future_complete(node, future, timeout_sec=a.timeout)
        resp = future.result()
        if resp is None:
            print(f"auth_call: no answer from {a.service}", file=sys.stderr)
            return 1
        print(f"{a.service}: {'ok' if resp.success else 'refused'}: {resp.message}")
        return 0 if resp.success else 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
