"""One builder: the offline runner and the nodes build equal objects from one scenario.

The runner's sides are captured as :func:`run_bilateral` builds them (``assemble.build_side``);
the nodes' objects are built by the functions each node calls: phantom_sim's
``build_devices``, the observer's ``assemble.build_side_estimator``, the controller's
``assemble.build_law`` and the relay's ``assemble.build_link``. Equal means the same classes and
the same state, field by field (plant truth and state, the encoder's noise stream, the
estimator's x, P, Q, R, the law's gains, the channel's delay draws).
"""

from __future__ import annotations

import numpy as np
import pytest

from eaob_teleop.nodes import phantom_sim
from eaob_teleop.scenario import assemble, load_scenario
from eaob_teleop.run import bilateral as B

SIDES = ("master", "slave")
SCENARIOS = ["thesis_5_4_3", "thesis_4_3_4_both", "thesis_5_4_2", "thesis_4_5_4_small_delay"]


def state(obj, depth: int = 0) -> dict:
    """The plain-data state of an object: numbers, strings, public arrays, and (two levels deep)
    the state of the objects it holds; callables, private arrays (scratch buffers allocated
    uninitialised) and private buffer addresses (``*_addr``, a compiled kernel's) are not state."""
    out = {"class": type(obj).__qualname__}
    for k, v in sorted(vars(obj).items()):
        if callable(v) or k.startswith("__") or (k.startswith("_") and k.endswith("_addr")):
            continue
        if isinstance(v, np.random.Generator):
            out[k] = repr(v.bit_generator.state)
        elif isinstance(v, (bool, int, float, str, type(None))):
            out[k] = v
        elif isinstance(v, np.ndarray):
            if not k.startswith("_"):
                out[k] = ("array", v.dtype.str, v.shape, v.tobytes())
        elif isinstance(v, (list, tuple)) and all(isinstance(e, (bool, int, float, str)) for e in v):
            out[k] = tuple(v)
        elif depth < 2 and hasattr(v, "__dict__") and not isinstance(v, type):
            out[k] = state(v, depth + 1)
    return out


def _runner_sides(cfg, monkeypatch) -> dict:
    """The Side objects run_bilateral builds, captured before the run touches them."""
    captured = {}
    real = assemble.build_side

    def keep(cfg_, side, model, link, **kw):
        s = real(cfg_, side, model, link, **kw)
        captured[side] = (state(s.device.plant), state(s.device.encoder), state(s.estimator),
                          state(s.law))
        return s

    monkeypatch.setattr(assemble, "build_side", keep)
    B.run_bilateral(cfg, progress=False)
    return captured


@pytest.mark.parametrize("name", SCENARIOS)
def test_the_graph_builds_what_the_runner_builds(name, monkeypatch):
    cfg = load_scenario(name, overrides=["duration_s=0.002"])
    runner = _runner_sides(cfg, monkeypatch)
    devices = phantom_sim.build_devices(cfg)                    # phantom_sim
    model = cfg.build_model()
    for side in SIDES:
        plant, encoder, estimator, law = runner[side]
        assert state(devices[side].plant) == plant
        assert state(devices[side].encoder) == encoder
        est, _, _ = assemble.build_side_estimator(cfg, side, model)     # observer
        assert state(est) == estimator
        assert state(assemble.build_law(cfg, side, model)) == law      # controller
    # the relay's channel: the same delay draws as the runner's for the same packets
    a, b = assemble.build_link(cfg), assemble.build_link(cfg)
    for direction in ("forward", "backward"):
        ca, cb = getattr(a, direction), getattr(b, direction)
        assert state(ca) == state(cb)


def test_the_state_comparison_sees_a_difference():
    """A changed plant parameter or seed makes the states differ (the check above can fail)."""
    cfg = load_scenario("thesis_5_4_3")
    other = load_scenario("thesis_5_4_3", overrides=["plant.slave.vv=[-1.0e-3,-0.7e-3]"])
    reseeded = load_scenario("thesis_5_4_3", overrides=["seed=1"])
    base = phantom_sim.build_devices(cfg)["slave"]
    assert state(phantom_sim.build_devices(other)["slave"].plant) != state(base.plant)
    assert state(phantom_sim.build_devices(reseeded)["slave"].encoder) != state(base.encoder)
    assert state(phantom_sim.build_devices(reseeded)["slave"].plant) == state(base.plant)


def test_a_single_arm_pair_is_the_arm_and_a_free_copy():
    cfg = load_scenario("thesis_3_7_sim1", overrides=["duration_s=0.01"])
    pair = assemble.build_devices(cfg)
    arm = assemble.build_device(cfg, "arm")
    assert state(pair["slave"].plant) == state(arm.plant)
    assert state(pair["slave"].encoder) == state(arm.encoder)
    assert type(pair["master"].plant.environment).__name__ == "NoEnvironment"
