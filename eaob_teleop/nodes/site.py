"""``site``: nodes of the graph composed in one process, on one rclpy EventsExecutor: one site's
nodes (device, observer, controller; optionally its realtime phantom_sim), or any other set, up
to the whole graph (phantom_sim, both sites, delay_relay and recorder: ``run_all.sh --composed
all``).

    site [--cpus LIST] [GLOBAL ROS ARGS...] --node KIND [--ros-args] ARGS... [--node KIND ...]...

``KIND`` is ``device``, ``observer``, ``controller``, ``phantom_sim``, ``delay_relay`` or
``recorder``; the tokens after it, up to the next ``--node``, are that node's ROS arguments,
exactly what the separate process gets after its ``--ros-args`` (a leading ``--ros-args`` is
accepted and ignored, so a script passes the very same argument list either way).
scripts/run_master.sh / run_slave.sh / run_all.sh ``--composed`` start a site this way
(eaob_teleop.launch.graph), e.g.::

    site --node device --ros-args --params-file config/nodes/device_master.yaml -r __ns:=/master \\
         --node observer --ros-args -r __ns:=/master -p role:=master -p scenario:=thesis_5_4_3 \\
         --node controller --ros-args --params-file config/nodes/controller_master.yaml \\
             -r __ns:=/master -p scenario:=thesis_5_4_3

``run_all.sh --composed all`` puts every node of the session in one such process (recorder,
delay_relay, both sites, phantom_sim for both devices, in that order), ``--composed split`` in
two processes pinned to one CPU each: phantom_sim + both sites on CPU 0, recorder + delay_relay
on CPU 1 (``--cpus``). In one process every message hop is an in-process DDS delivery (no
transport, no other process to wake), and the EventsExecutor runs the callbacks in the order
their events arrive.

``--cpus LIST`` (comma-separated CPU numbers, e.g. ``0`` or ``0,1``; only before the first
``--node``): the process pins itself to those CPUs (``os.sched_setaffinity``) before rclpy starts,
so every thread, the DDS ones included, inherits the mask. Not a ROS argument: it is removed
before the global arguments reach rclpy.

How the parameters reach each node: every node is constructed with its own arguments as
node-local ROS arguments, ``Node(cli_args=["--ros-args", *ARGS])``. rcl scopes node-local
arguments to that one node: its ``-r __ns:=`` / ``-r __node:=`` remaps, its ``--params-file``
(matched on the node's fully qualified name, as in a separate process: ``/master/device``,
``/**``, ...) and its ``-p name:=value`` overrides (typed by rcl's YAML parser, the same as on a
process command line) apply to it and to no other node of the process. So each composed node gets
exactly the parameters, names and namespace its separate process gets, through the same rcl code
path, with no argument parsing of our own beyond splitting at ``--node``. Tokens before the first
``--node`` are the process's global ROS arguments (e.g. ``--ros-args --log-level warn``): they
apply to every node, as the global arguments of any process do.

Sim time (lockstep: every node but phantom_sim has ``use_sim_time``): one ``/clock``
subscription for the whole process instead of one per node (:func:`share_sim_time`): the first
node on sim time keeps its rclpy TimeSource, which then sets every other such node's clock on each
/clock, and theirs drop their subscriptions. Every clock of the process reads the same time from
the same message, one delivery per step instead of one per node (a composed site: 3 -> 1; the
whole graph: 8 -> 1; the relay's and the recorder's own /clock subscriptions stay).

Spinning and stopping are :func:`eaob_teleop.nodes.runtime.run_nodes` (the stop handling of every
node's ``main``): an EventsExecutor driven by a ``spin_once(timeout_sec=0.1)`` loop (not
``spin()``: see Findings); SIGINT / SIGTERM shut the context down,
every node is destroyed (the recorder closes its bag), exit status 0.

Findings: docs/findings/nodes.md#site
"""

from __future__ import annotations

import os
import sys

from .runtime import run_nodes

__all__ = ["KINDS", "parse_site_args", "parse_cpus", "build_site", "share_sim_time", "main"]


def _kinds():
    from .controller import ControllerNode
    from .delay_relay import DelayRelayNode
    from .device import DeviceNode
    from .observer import ObserverNode
    from .phantom_sim import PhantomSimNode
    from .recorder import RecorderNode

    return {"device": DeviceNode, "observer": ObserverNode, "controller": ControllerNode,
            "phantom_sim": PhantomSimNode, "delay_relay": DelayRelayNode, "recorder": RecorderNode}


#: the node kinds a site composes
KINDS = ("device", "observer", "controller", "phantom_sim", "delay_relay", "recorder")


def parse_site_args(argv: list[str]) -> tuple[list[str], list[tuple[str, list[str]]]]:
    """``argv`` (without the program name) -> (global ROS args, [(kind, node ROS args), ...]).

    The node ROS args come back without a leading ``--ros-args``. Raises ValueError on an
    unknown kind, a ``--node`` without a kind, or no node at all."""
    if "--node" not in argv:
        raise ValueError("no --node KIND given")
    i = argv.index("--node")
    head, rest = list(argv[:i]), argv[i:]
    specs: list[tuple[str, list[str]]] = []
    for tok in rest:
        if tok == "--node":
            specs.append(("", []))
        elif not specs[-1][0]:
            if tok not in KINDS:
                raise ValueError(f"--node {tok}: unknown node kind (one of {', '.join(KINDS)})")
            specs[-1] = (tok, [])
        else:
            specs[-1][1].append(tok)
    for kind, args in specs:
        if not kind:
            raise ValueError("--node needs a KIND")
        if args[:1] == ["--ros-args"]:
            del args[0]
    return head, specs


def parse_cpus(head: list[str]) -> tuple[list[str], set[int] | None]:
    """Take ``--cpus LIST`` out of the global arguments ``head``: (the rest, the CPU set or None).
    Raises ValueError on a missing, malformed or empty list."""
    if "--cpus" not in head:
        return list(head), None
    i = head.index("--cpus")
    if i + 1 >= len(head):
        raise ValueError("--cpus needs a list of CPU numbers (e.g. 0 or 0,1)")
    try:
        cpus = {int(c) for c in head[i + 1].split(",") if c.strip()}
    except ValueError:
        raise ValueError(f"--cpus {head[i + 1]}: expected comma-separated CPU numbers") from None
    if not cpus or min(cpus) < 0:
        raise ValueError(f"--cpus {head[i + 1]}: expected comma-separated CPU numbers >= 0")
    return head[:i] + head[i + 2:], cpus


def build_site(specs, nodes: list, context=None) -> list:
    """Construct the nodes of ``specs`` ([(kind, ROS args)], as :func:`parse_site_args` returns)
    in ``context`` (None: the default one), each with its own node-local ``--ros-args``; every
    node is appended to ``nodes`` as soon as it exists (so a later failure can destroy it).
    Returns ``nodes``."""
    classes = _kinds()
    for kind, args in specs:
        nodes.append(classes[kind](context=context, cli_args=["--ros-args", *args]))
    share_sim_time(nodes)
    return nodes


def share_sim_time(nodes: list) -> int:
    """Drive the clocks of every node of ``nodes`` that runs on sim time from ONE /clock
    subscription: the first such node's TimeSource gets each /clock and sets every other one's
    clock with it (rclpy ``TimeSource.attach_clock``), and the others' TimeSources drop their
    subscriptions (``detach_node``). ``use_sim_time`` is read-only on these nodes
    (runtime.lock_use_sim_time), so no later parameter change can re-subscribe or stop one of
    them. Returns how many /clock subscriptions were dropped (0 with fewer than two such nodes,
    or when this rclpy has no ``Node._time_source``: then every node keeps its own)."""
    sim = [n for n in nodes if n.has_parameter("use_sim_time") and n.get_parameter("use_sim_time").value]
    host = getattr(sim[0], "_time_source", None) if sim else None
    if len(sim) < 2 or host is None:
        return 0
    dropped = 0
    for n in sim[1:]:
        ts = getattr(n, "_time_source", None)
        if ts is None:
            continue
        ts.detach_node()                       # its /clock subscription destroyed
        host.attach_clock(n.get_clock())       # set by the host's from now on
        dropped += 1
    return dropped


def main(args=None) -> None:
    argv = list(sys.argv if args is None else args)
    try:
        head, specs = parse_site_args(argv[1:])
        head, cpus = parse_cpus(head)
        if cpus is not None:
            # before rclpy.init: the DDS threads it starts inherit the calling thread's mask
            os.sched_setaffinity(0, cpus)
    except (ValueError, OSError) as e:
        print(f"site: {e}\nusage: site [--cpus LIST] [GLOBAL ROS ARGS...] --node KIND [--ros-args] "
              f"ARGS... [--node KIND ...]   (KIND: {', '.join(KINDS)})", file=sys.stderr)
        sys.exit(2)
    run_nodes(lambda nodes: build_site(specs, nodes), [argv[0], *head], executor="events")


if __name__ == "__main__":
    main()
