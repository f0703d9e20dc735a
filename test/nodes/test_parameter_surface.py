"""The parameter surface of a running graph describes what runs. Every parameter of every node
is read through the nodes' parameter services, as `ros2 param list / get / describe / dump`
read them (rcl_interfaces ListParameters, GetParameters, DescribeParameters), and checked
against the loaded scenario: with a scenario the structure parameters are the scenario's
(read-only, the scenario named as their source) or not declared at all; before, the observer of
a 2-DOF scenario said ``model: phantom_omni_3dof`` and ``order`` / ``form`` defaults that were
not running. A parameter given at start that disagrees with the scenario is refused."""

from __future__ import annotations

import time
from pathlib import Path

import numpy as np
import pytest
import rclpy
from rcl_interfaces.srv import DescribeParameters, GetParameters, ListParameters
from rclpy.parameter import Parameter, parameter_value_to_python

from eaob_teleop.scenario import assemble, load_scenario

from node_harness import whole_graph

ROOT = Path(__file__).resolve().parents[2]
SIDES = ("master", "slave")


def _call(ex, client, request, timeout=10.0):
    assert client.wait_for_service(timeout_sec=timeout), client.srv_name
    future = client.call_async(request)
    t_end = time.monotonic() + timeout
    while not future.done() and time.monotonic() < t_end:
        ex.spin_once(timeout_sec=0.02)
    assert future.done(), client.srv_name
    return future.result()


def _dump(ex, probe, fq: str) -> dict[str, tuple[object, object]]:
    """``{name: (value, descriptor)}`` of node ``fq``, through its parameter services."""
    clients = [probe.create_client(t, f"{fq}/{s}") for t, s in (
        (ListParameters, "list_parameters"), (GetParameters, "get_parameters"),
        (DescribeParameters, "describe_parameters"))]
    try:
        names = list(_call(ex, clients[0], ListParameters.Request()).result.names)
        values = _call(ex, clients[1], GetParameters.Request(names=names)).values
        described = _call(ex, clients[2], DescribeParameters.Request(names=names)).descriptors
        return {n: (parameter_value_to_python(v), d) for n, v, d in zip(names, values, described)}
    finally:
        for c in clients:
            probe.destroy_client(c)


@pytest.fixture(scope="module", params=["thesis_5_4_3", "thesis_5_4_3_nicosia"])
def surface(request, tmp_path_factory):
    """Every node of the graph (``run_all.sh --composed all``'s arguments) and its parameters."""
    with whole_graph(request.param, tmp_path_factory.mktemp("bag"), "_param_probe") as (ex, probe, _, fqs):
        out = {fq: _dump(ex, probe, fq) for fq in fqs}
    return load_scenario(request.param), out


def _from_scenario(params, name, cfg):
    value, d = params[name]
    assert d.read_only, name
    assert f"scenario {cfg.name}" in d.description, (name, d.description)
    return value


def test_every_node_was_read(surface):
    cfg, out = surface
    assert set(out) == {"/recorder", "/delay_relay", "/phantom_sim",
                        *(f"/{s}/{k}" for s in SIDES for k in ("device", "observer", "controller"))}
    assert all(len(p) > 5 for p in out.values())


def test_observer_structure_is_the_scenario_estimator(surface):
    cfg, out = surface
    model = cfg.build_model()
    for side in SIDES:
        p = out[f"/{side}/observer"]
        entry = cfg.data["estimators"][side]
        est, kind, _ = assemble.build_side_estimator(cfg, side, model)
        assert _from_scenario(p, "model", cfg) == model.name == cfg.data["model"]
        assert _from_scenario(p, "kind", cfg) == kind == entry["kind"]
        if kind == "ieaob":
            assert _from_scenario(p, "order", cfg) == entry.get("order", 1)
            assert _from_scenario(p, "form", cfg) == entry.get("form", "standard")
            assert _from_scenario(p, "estimate_theta", cfg) is bool(entry.get("estimate_theta", True))
            assert _from_scenario(p, "estimate_friction", cfg) is bool(entry.get("estimate_friction", True))
            # the tunables start at the scenario's values
            np.testing.assert_array_equal(p["x0"][0], est.x0)
            for name, m in (("P0", est.P0), ("Q", est.Q), ("R", est.R)):
                np.testing.assert_array_equal(p[name][0], np.diag(m))
        else:               # a baseline has no IEAOB structure and no live Q/R: none declared
            assert not {"order", "form", "estimate_theta", "estimate_friction", "x0", "Q"} & set(p)
        # the explicit-parameter structure of an observer without a scenario is not declared
        assert not {"theta", "vv", "vc"} & set(p)


def test_controller_device_sim_and_relay_say_what_runs(surface):
    cfg, out = surface
    model = cfg.build_model()
    for side in SIDES:
        c = out[f"/{side}/controller"]
        assert _from_scenario(c, "model", cfg) == model.name
        assert _from_scenario(c, "law", cfg) == cfg.data["controller"]["type"]
        if "variant" in cfg.data["controller"]:
            assert _from_scenario(c, "variant", cfg) == cfg.data["controller"]["variant"]
        assert f"scenario {cfg.name}:" in c["max_packet_age_s"][1].description
        d = out[f"/{side}/device"]
        assert list(d["joint_names"][0]) == model.joint_names == ["joint1", "joint3"]
        assert len(d["torque_limits"][0]) == len(d["damping"][0]) == model.n
    s = out["/phantom_sim"]
    assert _from_scenario(s, "model", cfg) == model.name
    assert list(_from_scenario(s, "joint_names", cfg)) == model.joint_names
    assert s["scenario"][0] == cfg.name
    # the relay runs the scenario's channel: no constant-delay parameters to contradict it
    r = out["/delay_relay"]
    assert r["scenario"][0] == cfg.name and not {"delay_forward_s", "delay_backward_s"} & set(r)


def test_a_parameter_that_contradicts_the_scenario_is_refused():
    from eaob_teleop.nodes.controller import ControllerNode
    from eaob_teleop.nodes.observer import ObserverNode

    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    try:
        base = [Parameter("role", value="slave"), Parameter("scenario", value="thesis_5_4_3")]
        for cls, bad, text in (
                (ObserverNode, Parameter("model", value="phantom_omni_3dof"), "model: 'phantom_omni_3dof'"),
                (ObserverNode, Parameter("order", value=2), "estimators.slave.order is 1"),
                (ControllerNode, Parameter("law", value="four_channel"), "controller.type is")):
            with pytest.raises(ValueError, match="the scenario decides") as info:
                cls(context=ctx, parameter_overrides=[*base, bad])
            assert text in str(info.value) and "thesis_5_4_3" in str(info.value)
        # the scenario's own value, given explicitly, is fine
        node = ObserverNode(context=ctx, parameter_overrides=[*base, Parameter("order", value=1)])
        assert node.get_parameter("order").value == 1
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
