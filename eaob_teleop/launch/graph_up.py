"""``python -m eaob_teleop.launch.graph_up [--timeout S] NODE...``: exit 0 once every fully
qualified node named is in the ROS graph, 1 with the missing names after --timeout seconds.

Why: the launcher's --duration starts only once the graph is up (a node stopped while still
importing cannot shut down cleanly); rclpy stays out of the launcher's own process."""

import argparse
import sys
import time

import rclpy


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("nodes", nargs="+", help="fully qualified node names, e.g. /master/controller")
    ap.add_argument("--timeout", type=float, default=60.0)
    a = ap.parse_args()
    from eaob_teleop.nodes.runtime import die_with_parent

    die_with_parent()                     # a launcher killed with SIGKILL takes this along too
    rclpy.init(args=[])
    node = rclpy.create_node("_graph_up")
    want = set(a.nodes)
    t_end = time.monotonic() + a.timeout
    try:
        while True:
            have = {(ns.rstrip("/") + "/" + name) for name, ns in node.get_node_names_and_namespaces()}
            missing = sorted(want - have)
            if not missing:
                return 0
            if time.monotonic() > t_end:
                print(f"nodes not up after {a.timeout:g} s: {', '.join(missing)}", file=sys.stderr)
                return 1
            time.sleep(0.1)
    except KeyboardInterrupt:
        return 1
    finally:
        node.destroy_node()
        rclpy.try_shutdown()


if __name__ == "__main__":
    sys.exit(main())
