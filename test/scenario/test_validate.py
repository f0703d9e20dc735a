"""Scenario loader: every file loads; overrides; each class of validation error names key and value."""

from pathlib import Path

import pytest

from eaob_teleop.scenario import (
    Scenario,
    apply_overrides,
    estimator_state_size,
    list_scenarios,
    load_scenario,
    load_yaml,
    parse_value,
    validate,
)
from eaob_teleop.errors import ConfigError
from eaob_teleop.models import make_model

SCEN_DIR = Path(__file__).resolve().parents[2] / "config" / "scenarios"
FILES = sorted(p.stem for p in SCEN_DIR.glob("*.yaml"))
BASE = "thesis_3_7_sim1"


def _err(overrides, name=BASE):
    with pytest.raises(ConfigError) as info:
        load_scenario(name, overrides)
    return info.value, str(info.value)


@pytest.mark.parametrize("name", FILES)
def test_every_scenario_file_validates(name):
    sc = load_scenario(name)
    assert sc.name == name and sc.description
    assert sc.dt > 0 and sc.duration_s > 0
    # defaults filled in
    assert {"plant", "sensor", "controller", "environment", "runner"} <= set(sc.data)
    header = (SCEN_DIR / f"{name}.yaml").read_text().splitlines()[0]
    assert header.startswith(f"# {name}:")


def test_expected_thesis_scenarios_present():
    expected = {"thesis_3_7_sim1", "thesis_3_7_sim1_disturbed", "thesis_3_7_sim1_lownoise", "thesis_3_7_sim2",
                "thesis_3_7_sim2_smooth", "thesis_3_8_2", "thesis_3_8_4", "thesis_5_3"}
    assert expected <= set(FILES)
    listed = {n for n, _, _ in list_scenarios()}
    assert set(FILES) <= listed


def test_yaml_floats_like_1e_minus_4():
    assert parse_value("[1e-4,1e-4]") == [1e-4, 1e-4]
    assert parse_value("5") == 5 and parse_value("null") is None and parse_value("abc") == "abc"
    assert load_yaml("a: 2.5E+3\nb: -1e-8\n") == {"a": 2500.0, "b": -1e-8}


def test_duplicate_key_rejected():
    with pytest.raises(ConfigError, match="duplicate key"):
        load_yaml("dt: 0.001\ndt: 0.002\n")


def test_overrides_dotted_keys_lists_and_removal():
    sc = load_scenario(BASE, ["duration_s=5", "estimators.ieaob1.R=[1e-4,1e-4]", "plant.q0.1=0.2",
                              "estimators.rtob=null", "seed=7"])
    assert sc.duration_s == 5.0 and sc.seed == 7
    assert sc["estimators"]["ieaob1"]["R"] == [1e-4, 1e-4]
    assert sc["plant"]["q0"] == [0.0, 0.2]
    assert "rtob" not in sc["estimators"]
    assert sc.overrides[0] == "duration_s=5"


def test_override_syntax_errors():
    e, msg = _err(["duration_s"])
    assert e.key == "--set" and "key=value" in msg and "'duration_s'" in msg
    e, msg = _err(["plant.q0.5=1"])
    assert e.key == "plant.q0.5" and "index out of range" in msg
    e, msg = _err(["dt.x=1"])
    assert e.key == "dt.x"


def test_unknown_scenario_name():
    e, msg = _err([], name="no_such_scenario")
    assert e.key == "scenario" and "no_such_scenario" in msg and BASE in msg


# --- one test per error class: the message names the dotted key and the value --------------

def test_error_unknown_top_level_key():
    e, msg = _err(["durration_s=5"])
    assert e.key == "durration_s" and "unknown key" in msg and "5" in msg


@pytest.mark.parametrize("override,key", [
    ("plant.mass=3", "plant.mass"),
    ("controller.Ki=1", "controller.Ki"),
    ("sensor.bias=0.1", "sensor.bias"),
    ("estimators.ieaob1.gain=4", "estimators.ieaob1.gain"),
    ("estimators.ieaob1.contact={q_te_free: 1e-4, q_te_contact: 0.5, te_threshold: 0.05, foo: 1}",
     "estimators.ieaob1.contact.foo"),
    ("environment.0.stifness=5", "environment.0.stifness"),
    ("desired.0.sines.0.ampl=1", "desired.0.sines.0.ampl"),
    ("runner.speed=2", "runner.speed"),
])
def test_error_unknown_nested_key(override, key):
    e, msg = _err([override])
    assert e.key == key and "unknown key" in msg


def test_error_unknown_model():
    e, msg = _err(["model=scara_4dof"])
    assert e.key == "model" and "scara_4dof" in msg and "planar_2dof" in msg


def test_error_unknown_estimator_kind():
    e, msg = _err(["estimators.ieaob1.kind=lqe"])
    assert e.key == "estimators.ieaob1.kind" and "'lqe'" in msg and "nicosia" in msg


def test_error_unknown_environment_type_and_law():
    e, msg = _err(["environment.0.type=magnet"])
    assert e.key == "environment.0.type" and "'magnet'" in msg
    e, msg = _err(["controller.law=pid"])
    assert e.key == "controller.law" and "'pid'" in msg


@pytest.mark.parametrize("override,key,size", [
    ("plant.q0=[0, 0, 0]", "plant.q0", "2"),
    ("plant.theta=[1.0]", "plant.theta", "2"),
    ("estimators.ieaob1.Q=[1e-10, 1e-10, 0.5]", "estimators.ieaob1.Q", "12"),
    ("estimators.ieaob1.x0=[0, 0, 0]", "estimators.ieaob1.x0", "12"),
    ("estimators.ieaob1.R=[1e-7, 1e-7, 1e-7]", "estimators.ieaob1.R", "2"),
    ("estimators.nicosia.K1=[20, 20, 20]", "estimators.nicosia.K1", "2"),
    ("controller.Kp=[49, 49, 49]", "controller.Kp", "2"),
    ("environment.0.stiffness=[5, 10, 15]", "environment.0.stiffness", "2"),
])
def test_error_wrong_vector_length(override, key, size):
    e, msg = _err([override])
    assert e.key == key and size in msg and "got" in msg


def test_error_vector_length_follows_estimator_state_size():
    # order 2 without theta/friction states: 2n + 2n = 8 states for the planar arm
    model = make_model("planar_2dof")
    assert estimator_state_size(model, {"order": 2, "estimate_theta": False, "estimate_friction": False}) == 8
    e, msg = _err(["estimators.ieaob1.order=2"])          # the 12-entry x0 no longer fits (14 states)
    assert e.key == "estimators.ieaob1.x0" and "14" in msg
    sc = load_scenario("thesis_3_7_sim2", ["estimators.ieaob2.Q=[1e-10,1e-10,1e-10,1e-10,0,0,0.5,0.5]"])
    assert len(sc["estimators"]["ieaob2"]["Q"]) == 8


@pytest.mark.parametrize("override,key", [
    ("dt=.nan", "dt"),
    ("duration_s=.inf", "duration_s"),
    ("plant.vv=[0.065, .nan]", "plant.vv"),
    ("estimators.ieaob1.R=[1e-7, .inf]", "estimators.ieaob1.R"),
    ("estimators.ndo.L=.nan", "estimators.ndo.L"),
])
def test_error_non_finite(override, key):
    e, msg = _err([override])
    assert e.key == key and "non-finite" in msg and ("nan" in msg or "inf" in msg)


@pytest.mark.parametrize("override,key,value", [
    ("estimators.ieaob1.Q=[1e-10,1e-10,1e-10,1e-10,0.0025,-0.0025,1e-10,1e-10,1e-10,1e-10,0.5,0.5]",
     "estimators.ieaob1.Q", "-0.0025"),
    ("estimators.ieaob1.P0=-1e-4", "estimators.ieaob1.P0", "-0.0001"),
    ("estimators.ieaob1.R=[1e-7, -1e-7]", "estimators.ieaob1.R", "-1e-07"),
    ("sensor.noise_var=-1e-4", "sensor.noise_var", "-0.0001"),
])
def test_error_negative_covariance(override, key, value):
    e, msg = _err([override])
    assert e.key == key and value in msg


@pytest.mark.parametrize("override,key,value", [
    ("controller.Kp=[49, -49]", "controller.Kp", "-49"),
    ("estimators.nicosia.K2=[-500, 500]", "estimators.nicosia.K2", "-500"),
    ("estimators.rtob.cutoff=-500", "estimators.rtob.cutoff", "-500"),
    ("environment.0.stiffness=[-5, 10]", "environment.0.stiffness", "-5"),
])
def test_error_negative_gain(override, key, value):
    e, msg = _err([override])
    assert e.key == key and value in msg


def test_error_wrong_type():
    e, msg = _err(["dt=fast"])
    assert e.key == "dt" and "'fast'" in msg
    e, msg = _err(["estimators.ieaob1.estimate_theta=maybe"])
    assert e.key == "estimators.ieaob1.estimate_theta"
    e, msg = _err(["desired=[]"])
    assert e.key == "desired" and "2" in msg


def test_error_estimator_loop_reference():
    e, msg = _err(["estimators.rtob.loop=ghost"])
    assert e.key == "estimators.rtob.loop" and "'ghost'" in msg
    sc = load_scenario(BASE, ["estimators.rtob.loop=ieaob1"])
    assert sc["estimators"]["rtob"]["loop"] == "ieaob1"


def test_error_is_value_error_and_validate_direct():
    assert issubclass(ConfigError, ValueError)
    with pytest.raises(ValueError):
        validate([1, 2])
    data = load_yaml(SCEN_DIR / f"{BASE}.yaml")
    sc = Scenario.from_dict(data, name="x", overrides=["duration_s=1"])
    assert sc.duration_s == 1.0
    # the source dict is not modified by overrides or defaults
    assert data["duration_s"] == 20.0 and "qd0" in data["plant"]
    assert apply_overrides(data, ["a.b=1"])["a"] == {"b": 1} and "a" not in data


def test_hunt_crossley_wall_per_joint_values_validate():
    """A joint-space Hunt-Crossley wall takes per-joint vectors like the spring wall."""
    from eaob_teleop.scenario import load_scenario

    cfg = load_scenario("thesis_3_7_sim1", [
        "environment=[{type: hunt_crossley, stiffness: [5.0, 10.0], position: [0.3, 0.3], "
        "exponent: 1.5, damping: [0.1, 0.1], direction: [1, 1]}]"])
    assert cfg.data["environment"][0]["stiffness"] == [5.0, 10.0]
