"""What every node's ``main()`` does (the Jazzy pattern of ros2/demos)."""

from __future__ import annotations

import os
import signal
import sys
import threading

import rclpy
from rclpy.executors import ExternalShutdownException, SingleThreadedExecutor
from rclpy.signals import SignalHandlerOptions

__all__ = ["publish_diagnostics", "run_node", "run_nodes", "make_executor", "die_with_parent"]


def make_executor(kind: str = "single", context=None):
    """``"events"``: rclpy's EventsExecutor (4-5x the message rate of the single-threaded one
    here); ``"single"``: SingleThreadedExecutor."""
    if kind == "events":
        from rclpy.experimental import EventsExecutor

        return EventsExecutor(context=context)
    return SingleThreadedExecutor(context=context)


def run_node(node_cls, args=None, executor: str = "events") -> None:
    """Init, spin ``node_cls()`` until Ctrl-C or shutdown, then destroy and shut down cleanly
    (:func:`run_nodes` with one node)."""
    run_nodes(lambda nodes: nodes.append(node_cls()), args, executor)


#: set by scripts/_launch.sh for the processes it starts: they die with it, however it ends
DIE_WITH_PARENT_ENV = "EAOB_DIE_WITH_PARENT"


def die_with_parent(sig: int = signal.SIGTERM) -> bool:
    """If the launcher asked for it (``EAOB_DIE_WITH_PARENT`` = the launcher's pid), have the
    kernel send this process ``sig`` when its parent dies (Linux ``prctl(PR_SET_PDEATHSIG)``), so
    the nodes of a launcher killed with SIGKILL, or stopped by a second Ctrl-C mid-stop, stop
    too instead of running on as orphans. A parent already gone when this runs is caught by
    comparing ``getppid()`` with the launcher's pid. Returns True if armed."""
    want = os.environ.get(DIE_WITH_PARENT_ENV, "")
    if not want.isdigit() or not sys.platform.startswith("linux"):
        return False
    try:
        import ctypes

        libc = ctypes.CDLL(None, use_errno=True)
        if libc.prctl(1, int(sig), 0, 0, 0) != 0:       # PR_SET_PDEATHSIG = 1
            return False
    except (OSError, AttributeError):
        return False
    if os.getppid() != int(want):                        # the launcher died before we armed
        os.kill(os.getpid(), sig)
    return True


def run_nodes(build, args=None, executor: str = "events") -> None:
    """Init, ``build(nodes)`` (appends the nodes to the list it is given, so the ones made before
    a failing one are still destroyed), spin them all on one executor until Ctrl-C or shutdown,
    then destroy every node and shut down cleanly.

    The spin is a loop of ``spin_once(timeout_sec=0.1)``: in these wheels
    ``EventsExecutor.spin()`` busy-waits at 100 % of a core, a spin_once loop does not.

    Stop signals (SIGINT / SIGTERM), called from the main thread: the first one only sets a flag
    that ends the loop after the current ``spin_once`` (within 0.1 s), so a stop never lands in
    the middle of a callback or of rclpy's own bookkeeping. rclpy's handlers are not installed:
    they shut the context down from another thread while callbacks still publish (the
    EventsExecutor logs each such failure as FATAL), and a KeyboardInterrupt raised at an
    arbitrary bytecode can leave an rclpy ``Task`` half-built, whose ``__del__`` then prints a
    traceback at exit. A second signal (a tired user's second Ctrl-C, a stuck callback) raises
    KeyboardInterrupt at once; the nodes are still destroyed. Off the main thread (tests) no
    handler is touched; any exception raised once ``rclpy.ok()`` is false is a clean stop.
    """
    die_with_parent()
    stop: list = []
    own = threading.current_thread() is threading.main_thread()

    def _stop(signum, frame):
        stop.append(signum)
        if len(stop) > 1:
            raise KeyboardInterrupt

    rclpy.init(args=args, signal_handler_options=SignalHandlerOptions.NO if own else None)
    old = {s: signal.signal(s, _stop) for s in (signal.SIGINT, signal.SIGTERM)} if own else {}
    nodes: list = []
    try:
        build(nodes)
        ex = make_executor(executor)
        for node in nodes:
            ex.add_node(node)
        while rclpy.ok() and not stop:
            ex.spin_once(timeout_sec=0.1)
    except (KeyboardInterrupt, ExternalShutdownException):
        pass
    except Exception:
        if rclpy.ok() and not stop:
            raise
        # the context was shut down under spin_once, or a second signal interrupted it: a stop
    finally:
        for node in reversed(nodes):
            node.destroy_node()
        rclpy.try_shutdown()
        for s, handler in old.items():
            signal.signal(s, handler)


def publish_diagnostics(node, publisher, status, values: dict) -> None:
    """Fill ``status.values`` from ``values`` (key -> anything str() can show) and publish it
    on ``publisher`` (/diagnostics) as a one-status DiagnosticArray stamped with the node's clock."""
    from diagnostic_msgs.msg import DiagnosticArray, KeyValue

    status.values = [KeyValue(key=str(k), value=str(v)) for k, v in values.items()]
    arr = DiagnosticArray()
    arr.header.stamp = node.get_clock().now().to_msg()
    arr.status = [status]
    publisher.publish(arr)


# --- the safety plumbing every node shares ----------------------------------------------------


def guarded(fn):
    """Decorator for a node's subscription / timer callbacks: no message content can raise out
    of a callback. An exception is counted (``node.callback_errors[name]``), kept as
    ``node.last_callback_error`` and logged (throttled), and the node keeps running; the
    callback's effect for that message is simply absent (no output: the downstream gates, and
    in the end the device's watchdog, act)."""
    import functools

    @functools.wraps(fn)
    def wrapper(self, *args, **kwargs):
        try:
            return fn(self, *args, **kwargs)
        except Exception as exc:  # noqa: BLE001 - the point: nothing escapes a callback
            record_callback_error(self, fn.__name__, exc)
            return None
    return wrapper


def guarded_service(fn):
    """As :func:`guarded`, for ``(request, response)`` service callbacks: a failure answers
    ``success=False`` with the reason instead of leaving the caller without a response."""
    import functools

    @functools.wraps(fn)
    def wrapper(self, request, response):
        try:
            return fn(self, request, response)
        except Exception as exc:  # noqa: BLE001
            record_callback_error(self, fn.__name__, exc)
            response.success = False
            response.message = f"failed: {type(exc).__name__}: {exc}"
            return response
    return wrapper


def record_callback_error(node, name: str, exc: BaseException) -> None:
    errs = node.__dict__.setdefault("callback_errors", {})
    errs[name] = errs.get(name, 0) + 1
    node.last_callback_error = f"{name}: {type(exc).__name__}: {exc}"
    try:
        node.get_logger().error(f"callback {name} failed ({type(exc).__name__}: {exc}); "
                                "counted, the node keeps running", throttle_duration_sec=1.0)
    except Exception:  # noqa: BLE001 - logging itself must not take the node down
        pass


def callback_error_values(node) -> dict:
    """``callback_errors`` (total) and the last one, for /diagnostics."""
    errs = node.__dict__.get("callback_errors", {})
    out = {"callback_errors": sum(errs.values())}
    if errs:
        out["last_callback_error"] = node.__dict__.get("last_callback_error", "")
    return out


def lock_use_sim_time(node) -> None:
    """Refuse a run-time change of ``use_sim_time``: a running node's clock source is fixed at
    start (flipping it on a running relay froze the link; on a device it would move the
    watchdog's time base)."""
    from rcl_interfaces.msg import SetParametersResult

    start = bool(node.get_parameter("use_sim_time").value)

    def _validate(params):
        for p in params:
            if p.name == "use_sim_time" and bool(p.value) != start:
                return SetParametersResult(successful=False, reason=(
                    f"use_sim_time cannot be changed on a running node (started with {start}); "
                    "restart the node to change its clock"))
        return SetParametersResult(successful=True)

    node.add_on_set_parameters_callback(_validate)


def stamp_ns(stamp) -> int:
    """builtin_interfaces/Time -> integer ns (exact: no float on the way)."""
    return stamp.sec * 1_000_000_000 + stamp.nanosec


def now_ns(node) -> int:
    """The node's clock (ns): system time, or /clock under ``use_sim_time``."""
    return node.get_clock().now().nanoseconds


def duplicate_nodes(node) -> int:
    """How many nodes in the graph have this node's fully qualified name (1 = only itself; 0 if
    discovery has not seen itself yet)."""
    name, ns = node.get_name(), node.get_namespace()
    try:
        return sum(1 for n, s in node.get_node_names_and_namespaces() if n == name and s == ns)
    except Exception:  # noqa: BLE001 - a graph query failing at shutdown is no duplicate
        return 1


def graph_health(node, topics: dict[str, int] | None = None) -> tuple[list[str], dict]:
    """Problems of the graph around ``node`` for /diagnostics: a duplicate of its fully qualified
    name (two ``/slave/observer``), and more publishers than expected on the ``topics`` it
    listens to (``{topic: expected}``, e.g. ``{"torque_cmd": 1}``; a second publisher is a
    duplicate node or a stranger). Returns (messages, values)."""
    msgs, values = [], {}
    count = duplicate_nodes(node)
    values["instances"] = count
    if count > 1:
        msgs.append(f"duplicate node: {count} instances of {node.get_fully_qualified_name()}")
    for topic, expected in (topics or {}).items():
        try:
            k = node.count_publishers(topic)
        except Exception:  # noqa: BLE001
            continue
        values[f"publishers_{topic.strip('/').replace('/', '_')}"] = k
        if k > expected:
            msgs.append(f"{k} publishers on {topic} (expected {expected})")
    return msgs, values


#: a control-chain input's queue depth with ``use_sim_time`` (lockstep: every sample, in order)
LOCKSTEP_DEPTH = 10


def declare_input_depth(node) -> int:
    """Declare the read-only ``input_depth`` parameter and return the depth of the node's
    control-chain subscriptions: 0 (the default) means 1 in realtime, where the newest sample
    wins and a consumer that fell behind skips the rest instead of working off stale ones, and
    :data:`LOCKSTEP_DEPTH` with ``use_sim_time`` (lockstep), where every sample is stepped."""
    from rcl_interfaces.msg import IntegerRange, ParameterDescriptor

    node.declare_parameter("input_depth", 0, ParameterDescriptor(
        description="queue depth of the control-chain input: 0 = 1 (latest wins) in realtime, "
                    f"{LOCKSTEP_DEPTH} with use_sim_time (lockstep: every sample)", read_only=True,
        integer_range=[IntegerRange(from_value=0, to_value=1000, step=1)]))
    depth = int(node.get_parameter("input_depth").value)
    if depth > 0:
        return depth
    return LOCKSTEP_DEPTH if node.get_parameter("use_sim_time").value else 1


def with_message_info(sub) -> None:
    """Have ``sub``'s callback also get the message info. Its signature is ``(msg, info=None)``,
    so rclpy types it MessageOnly; this sets WithMessageInfo by hand: the SingleThreadedExecutor
    then calls ``callback(msg, info)``, the EventsExecutor of these wheels
    ``callback((msg, info))`` (one tuple, which is why a two-argument callback fails there with
    "SystemError: null argument to internal routine"); the callback takes both forms."""
    try:
        from rclpy.subscription import Subscription

        sub._callback_type = Subscription.CallbackType.WithMessageInfo
    except (ImportError, AttributeError):  # pragma: no cover - another rclpy: no counting
        pass


class SkipCounter:
    """The samples a latest-wins subscription never took: the gaps of the publisher's
    ``publication_sequence_number`` (rclpy's message info) between the samples it did take.
    One publisher per topic is assumed (a second one is reported by :func:`graph_health`); a
    number that goes back (a restarted publisher) starts the count afresh.

    A raw subscription (:meth:`subscribe` with ``decode``) also counts the payloads its decoder
    refused: ``malformed``, and the last one in words in ``last_malformed``."""

    def __init__(self) -> None:
        self.skipped = 0
        self.malformed = 0
        self.last_malformed = ""
        self._last: int | None = None

    def subscribe(self, node, msg_type, topic: str, callback, depth: int, *, decode=None):
        """``node.create_subscription`` whose callback gets the message only, counting skips.

        ``decode`` (``bytes -> message``, raising ``ValueError`` for a payload it refuses, e.g.
        :func:`eaob_teleop.bag.cdr.decode_joint_state`): the subscription is raw (rclpy hands
        over the serialized payload and does not deserialize it; the topic's type is still
        ``msg_type``) and ``callback`` gets ``decode(payload)``. A payload the decoder refuses,
        or on which it fails in any other way, is counted (``malformed``, ``last_malformed``
        names the topic and the reason) and ``callback`` is not called: bytes from anyone on
        the topic never raise out of the subscription. Skips are counted either way (the
        message info comes with raw payloads too, in both executors' forms)."""
        raw = decode is not None

        def on_message(msg, info=None):
            if info is None and type(msg) is tuple:   # the EventsExecutor's one (msg, info) argument
                msg, info = msg
            self.note(info)
            if raw:
                try:
                    msg = decode(msg)
                except Exception as exc:  # noqa: BLE001 - a stranger's bytes are a count, never a crash
                    self.malformed += 1
                    self.last_malformed = f"{topic}: {exc if isinstance(exc, ValueError) else repr(exc)}"
                    return None
            return callback(msg)

        sub = node.create_subscription(msg_type, topic, on_message, depth, raw=raw)
        with_message_info(sub)
        return sub

    def note(self, info) -> None:
        try:
            seq = int(info.get("publication_sequence_number") or 0)
        except (AttributeError, TypeError, ValueError):
            return
        if seq <= 0:
            return
        if self._last is not None and seq > self._last + 1:
            self.skipped += seq - self._last - 1
        self._last = seq


def declare_from_scenario(node, name: str, value, source: str, description: str, **descriptor):
    """Declare the read-only parameter ``name`` with the value the scenario gives it, naming the
    scenario as its source in the description, so ``ros2 param get`` / ``describe`` say what
    runs. A value given for it at start (a params file, ``-p``) that disagrees is an error, not a
    parameter that describes a filter or a law that is not running.

    Raises:
        ValueError: the given value is not the scenario's; the message names both and the source.
    """
    from rcl_interfaces.msg import ParameterDescriptor

    node.declare_parameter(name, value, ParameterDescriptor(
        description=f"{description} (from {source}; read-only)", read_only=True, **descriptor))
    got = node.get_parameter(name).value
    same = (list(got) == list(value)) if isinstance(value, (list, tuple)) else got == value
    if not same:
        raise ValueError(f"{name}: {got!r} was given, but {source} is {value!r}; with a scenario "
                         f"the scenario decides (drop the parameter or change the scenario)")
    return got


def _as_floats(value) -> list[float] | None:
    """``value`` (a list, or the text of one) as floats, or None if it is not a list of numbers."""
    if isinstance(value, str):
        import yaml

        try:
            value = yaml.safe_load(value)
        except yaml.YAMLError:
            return None
    if not isinstance(value, (list, tuple)) or any(isinstance(x, bool) for x in value):
        return None
    try:
        return [float(x) for x in value]
    except (TypeError, ValueError):
        return None


def _as_float(value) -> float | None:
    if isinstance(value, bool):
        return None
    try:
        return float(value)
    except (TypeError, ValueError):
        return None


def _coerce(node, param):
    """``param`` with the declared float type where ros2cli's type guess missed it, else as is."""
    from rclpy.parameter import Parameter

    T = Parameter.Type
    if not node.has_parameter(param.name) or param.type_ == T.NOT_SET:
        return param
    declared = node.get_parameter(param.name).type_
    if declared == T.DOUBLE_ARRAY and param.type_ in (T.STRING, T.STRING_ARRAY, T.INTEGER_ARRAY):
        values = _as_floats(param.value)
        if values is not None:
            return Parameter(param.name, T.DOUBLE_ARRAY, values)
    elif declared == T.DOUBLE and param.type_ in (T.STRING, T.INTEGER):
        value = _as_float(param.value)
        if value is not None:
            return Parameter(param.name, T.DOUBLE, value)
    return param


def accept_cli_values(node) -> None:
    """Take parameter sets as ros2cli sends them. ``ros2 param load`` (rclpy's
    ``parameter_dict_from_yaml_file``) and ``ros2 param set`` guess each value's type by
    re-parsing its text as YAML 1.1, where ``1e-07`` is not a float (no dot): a dumped array
    such as ``Q: [1.0e-07, ..., 0.0001]`` arrives as a STRING (or a STRING_ARRAY), ``1e-07`` alone
    as a STRING, ``[0, 0]`` as an INTEGER_ARRAY, and rclpy refuses each ("Wrong parameter type";
    ros2/ros2cli#834, ros2/rclpy#1672). Declared double and double-array parameters take such a
    value when every entry is a number (a pre-set callback converts it before rclpy's type check);
    the node's own checks then apply as to any set. Anything else is left to rclpy's refusal."""
    node.add_pre_set_parameters_callback(lambda params: [_coerce(node, p) for p in params])


def declare_auth_key(node, what: str) -> bytes | None:
    """Declare the read-only ``auth_key_file`` parameter and return the session key it names
    (:func:`eaob_teleop.network.auth.load_key`), or None without one, said once in the log
    (``what``: what then goes unauthenticated). The key itself is never logged."""
    from rcl_interfaces.msg import ParameterDescriptor

    from ..network.auth import load_key

    node.declare_parameter("auth_key_file", "", ParameterDescriptor(
        description="path of the per-session secret (both sites read the same file): "
                    f"{what} are signed and checked (HMAC-SHA256); empty = unauthenticated",
        read_only=True))
    path = str(node.get_parameter("auth_key_file").value)
    if not path:
        node.get_logger().warning(f"no auth_key_file: {what} are not authenticated; anyone on "
                                  "ROS_DOMAIN_ID can send them (README 'Two hosts')")
        return None
    key, warnings = load_key(path)
    for w in warnings:
        node.get_logger().warning(w)
    return key


def auth_refusal_values(node) -> dict:
    """The refusals of :func:`safety_service` (``auth_refused_<NAME>`` and the last one), for
    /diagnostics; empty for a node without safety services."""
    refused = node.__dict__.get("auth_refused", {})
    if not refused:
        return {}
    return {**{f"auth_refused_{k}": v for k, v in refused.items()},
            "last_auth_refusal": node.__dict__.get("last_auth_refusal", "")}


def safety_service(node, name: str, action, key: bytes | None) -> None:
    """Offer the safety service ``~/NAME`` (std_srvs/Trigger), whose ``action()`` returns the
    response message. With a session key a stranger must not operate it: the Trigger then only
    refuses (naming the way) and ``~/NAME_auth`` (eaob_teleop_msgs/srv/AuthTrigger) acts for a
    request whose code (network/auth.py ``request_mac`` over the fully qualified service name
    and the stamp) is right and whose stamp is newer than the last accepted one and within 5 s
    of this node's wall clock. Refusals are counted in ``node.auth_refused[NAME]`` and the last
    one kept in ``node.last_auth_refusal``."""
    import time

    from std_srvs.srv import Trigger

    from ..network.auth import RequestGuard, verify_request

    refused = node.__dict__.setdefault("auth_refused", {})
    refused.setdefault(name, 0)
    node.__dict__.setdefault("last_auth_refusal", "")
    fq = f"{node.get_fully_qualified_name().rstrip('/')}/{name}_auth"

    def refuse(response, why: str):
        refused[name] += 1
        node.last_auth_refusal = f"{name}: {why}"
        node.get_logger().warning(f"refused {name}: {why}", throttle_duration_sec=1.0)
        response.success, response.message = False, f"refused: {why}"
        return response

    @guarded_service
    def plain(self, request, response):
        if key is not None:
            return refuse(response, f"this node authenticates its operators (auth_key_file): call "
                                    f"{fq} (python -m eaob_teleop.nodes.auth_call {fq} --key-file FILE)")
        response.success, response.message = True, action()
        return response

    node.create_service(Trigger, f"~/{name}", lambda req, resp: plain(node, req, resp))
    if key is None:
        return
    from eaob_teleop_msgs.srv import AuthTrigger

    guard = RequestGuard()

    @guarded_service
    def signed(self, request, response):
        ns = stamp_ns(request.stamp)
        if not verify_request(key, request.mac, fq, ns):
            return refuse(response, "wrong authentication code")
        why = guard.problem(ns, time.time_ns())
        if why is not None:
            return refuse(response, why)
        response.success, response.message = True, action()
        return response

    node.create_service(AuthTrigger, f"~/{name}_auth", lambda req, resp: signed(node, req, resp))
