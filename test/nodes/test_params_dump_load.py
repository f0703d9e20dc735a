"""`ros2 param dump` / `ros2 param load` round trip, through the same parameter services the
ros2cli uses (rclpy's AsyncParameterClient; ros2cli itself is not installable here)."""

import numpy as np
import rclpy
import yaml
from rclpy.executors import SingleThreadedExecutor
from rclpy.parameter import Parameter
from rclpy.parameter_client import AsyncParameterClient

from eaob_teleop.nodes.observer import ObserverNode


def _spin_until(ex, fut, timeout=10.0):
    import time
    t0 = time.monotonic()
    while not fut.done():
        ex.spin_once(timeout_sec=0.05)
        assert time.monotonic() - t0 < timeout, "timed out"
    return fut.result()


def _dump(ex, client, node_name):
    """What `ros2 param dump NODE` prints: {NODE: {ros__parameters: {name: value}}}."""
    names = list(_spin_until(ex, client.list_parameters()).result.names)
    values = _spin_until(ex, client.get_parameters(names)).values
    params = {}
    for name, v in zip(names, values):
        value = rclpy.parameter.parameter_value_to_python(v)
        if isinstance(value, float):
            value = float(value)
        elif not isinstance(value, (str, bool, int)):
            value = [float(x) if isinstance(x, float) else x for x in value]
        params[name] = value
    return {node_name: {"ros__parameters": params}}


def test_dump_then_params_file_and_load_reproduce_the_parameters(tmp_path):
    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        node = ObserverNode(context=ctx, namespace="/slave", parameter_overrides=[
            Parameter("model", value="planar_2dof"), Parameter("role", value="slave"),
            Parameter("R", value=[2e-4, 3e-4])])
        h = rclpy.create_node("cli", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        ex.add_node(h)
        client = AsyncParameterClient(h, "/slave/observer")
        assert client.wait_for_services(timeout_sec=10.0)
        q = [float(v) for v in np.diag(node.est.Q)]
        q[-1] = 7.0
        assert _spin_until(ex, client.set_parameters([Parameter("Q", value=q)])).results[0].successful
        dump = _dump(ex, client, "/slave/observer")
        path = tmp_path / "dump.yaml"
        path.write_text(yaml.safe_dump(dump))
        # ros2 param load on the running node: read-only parameters are refused, the rest applies
        q[-1] = 9.0
        path2 = tmp_path / "load.yaml"
        path2.write_text(yaml.safe_dump({"/slave/observer": {"ros__parameters": {"Q": q}}}))
        # typed parameters through the set_parameters service (what `ros2 param load` sends, text
        # included, is test_ros2_param_load_of_a_dump_works_for_every_node below)
        loaded = yaml.safe_load(path2.read_text())["/slave/observer"]["ros__parameters"]
        params = [Parameter(k, value=v) for k, v in loaded.items()]
        results = _spin_until(ex, client.set_parameters(params)).results
        assert all(r.successful for r in results), [r.reason for r in results]
        assert np.diag(node.est.Q)[-1] == 9.0
        node.destroy_node()
        h.destroy_node()
    finally:
        ctx.try_shutdown()
    # --params-file with the dump reproduces every parameter of the first node
    ctx = rclpy.Context()
    rclpy.init(context=ctx, args=["--ros-args", "--params-file", str(path)])
    try:
        again = ObserverNode(context=ctx, namespace="/slave")
        for name, value in dump["/slave/observer"]["ros__parameters"].items():
            if name in ("Q",):
                continue
            got = again.get_parameter(name).value
            if isinstance(value, list) and all(isinstance(v, str) for v in value):
                assert list(got) == value, name
            elif isinstance(value, list):
                np.testing.assert_array_equal(np.asarray(got, dtype=float), np.asarray(value, dtype=float))
            else:
                assert got == value, name

        assert np.diag(again.est.Q)[-1] == 7.0          # the dumped value (before the load)
        np.testing.assert_array_equal(np.diag(again.est.R), [2e-4, 3e-4])
        again.destroy_node()
    finally:
        ctx.try_shutdown()


def test_ros2_param_load_of_a_dump_works_for_every_node(tmp_path):
    """For every node of the graph: `ros2 param dump` to a file (yaml.dump, as ros2cli writes
    it, so Q = [1.0e-07, ...]), one tunable changed in the file, then `ros2 param load` of it
    through rclpy's AsyncParameterClient.load_parameter_file (parameter_dict_from_yaml_file, the
    requests ros2cli sends: the arrays re-parsed from str(list), so Q and P0 arrive as STRINGs).
    Every writable parameter is set (the changed ones take effect), every read-only one is
    refused as read-only and unchanged. Before, Q and P0 were refused: "Wrong parameter type,
    expected 'Type.DOUBLE_ARRAY' got 'Type.STRING'"."""
    from rcl_interfaces.msg import ParameterType
    from rcl_interfaces.srv import DescribeParameters

    from node_harness import whole_graph

    #: the tunable changed in each node's dump, and how the node shows it took effect
    changes = {
        "/slave/observer": ("Q", lambda v: [*v[:-1], 1.0e-05],
                            lambda n: np.diag(n.est.Q)[-1] == 1.0e-05),
        "/master/device": ("damping", lambda v: [0.01] * len(v),
                           lambda n: list(n.get_parameter("damping").value) == [0.01, 0.01]),
        "/slave/controller": ("max_packet_age_s", lambda v: 0.25, lambda n: n.law.max_age_s == 0.25),
    }
    with whole_graph("thesis_5_4_3", tmp_path / "bag", "cli") as (ex, h, by_name, fqs):
        for fq in fqs:
            client = AsyncParameterClient(h, fq)
            assert client.wait_for_services(timeout_sec=10.0), fq
            dump = _dump(ex, client, fq)             # what `ros2 param dump FQ` writes
            params = dump[fq]["ros__parameters"]
            if fq in changes:
                name, change, _ = changes[fq]
                params[name] = change(params[name])
            path = tmp_path / (fq.strip("/").replace("/", "__") + ".yaml")
            path.write_text(yaml.dump(dump, default_flow_style=False))
            sent = rclpy.parameter.parameter_dict_from_yaml_file(str(path))
            if fq == "/slave/observer":      # what ros2cli sends: the exponent arrays as text
                assert sent["Q"].value.type == ParameterType.PARAMETER_STRING
            described = _spin_until(ex, h.create_client(DescribeParameters, f"{fq}/describe_parameters")
                                    .call_async(DescribeParameters.Request(names=list(params)))).descriptors
            read_only = {d.name for d in described if d.read_only}
            before = {k: by_name[fq].get_parameter(k).value for k in params}
            results = _spin_until(ex, client.load_parameter_file(str(path))).results
            by = dict(zip(sent, results))
            for name, r in by.items():
                if name in read_only:
                    assert not r.successful and "read-only" in r.reason, (fq, name, r.reason)
                    got = by_name[fq].get_parameter(name).value
                    assert (list(got) == list(before[name]) if isinstance(got, (list, tuple))
                            else got == before[name]), (fq, name)
                else:
                    assert r.successful, (fq, name, r.reason)
            assert set(by) - read_only, fq                    # something writable was loaded
            if fq in changes:
                assert changes[fq][2](by_name[fq]), fq


def test_ros2_param_set_takes_exponent_text():
    """`ros2 param set /slave/observer Q "[1e-07, ...]"` and `... R 2e-4` style values: ros2cli
    guesses the type from the text (rclpy.parameter.get_parameter_value), and YAML 1.1 reads
    1e-07 as a string; the node takes them as numbers and still checks them."""
    from rcl_interfaces.msg import ParameterType
    from rclpy.parameter import get_parameter_value

    ctx = rclpy.Context()
    rclpy.init(context=ctx)
    try:
        node = ObserverNode(context=ctx, namespace="/slave", parameter_overrides=[
            Parameter("model", value="planar_2dof"), Parameter("role", value="slave")])
        h = rclpy.create_node("cli", context=ctx)
        ex = SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        ex.add_node(h)
        client = AsyncParameterClient(h, "/slave/observer")
        assert client.wait_for_services(timeout_sec=10.0)

        def cli_set(name, text):
            from rcl_interfaces.msg import Parameter as ParameterMsg
            msg = ParameterMsg(name=name, value=get_parameter_value(string_value=text))
            return _spin_until(ex, client.set_parameters([msg])).results[0], msg.value.type

        nx = node.est.nx
        r, t = cli_set("Q", "[" + ", ".join(["1e-07"] * (nx - 1) + ["0.5"]) + "]")
        assert t != ParameterType.PARAMETER_DOUBLE_ARRAY and r.successful, r.reason   # text arrives
        assert np.diag(node.est.Q)[0] == 1e-07 and np.diag(node.est.Q)[-1] == 0.5
        r, t = cli_set("R", "[2e-4, 3e-4]")                      # all text: a STRING_ARRAY
        assert r.successful, r.reason
        np.testing.assert_array_equal(np.diag(node.est.R), [2e-4, 3e-4])
        r, _ = cli_set("R", "[2e-4, -1e-3]")                     # a number, but out of range
        assert not r.successful and "R" in r.reason
        r, _ = cli_set("R", "[2e-4, abc]")                       # no number: rclpy's refusal
        assert not r.successful and "type" in r.reason.lower()
        np.testing.assert_array_equal(np.diag(node.est.R), [2e-4, 3e-4])
        node.destroy_node()
        h.destroy_node()
    finally:
        ctx.try_shutdown()
