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
        # `ros2 param load`: the file's parameters through the set_parameters service. rclpy 7.1's
        # parameter_dict_from_yaml_file (which ros2cli uses too) re-parses str(list) and turns
        # [1.0e-10, ...] into a STRING ("1e-10" is no float in YAML 1.1), so the file is read
        # with yaml here and sent as typed parameters (see docs/NOTES.md)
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
