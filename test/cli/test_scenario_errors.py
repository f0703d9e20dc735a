"""eaob-scenario run: every bad scenario input is ONE line on stderr, exit code 2, naming the dotted
key and the names it allows; nothing is written. One table per scenario type: single arm
(computed torque), single-arm estimator comparisons under an external force profile, bilateral
(joint-space and task-space environments, impedance-hand operator, side options of a law,
channels). The whole surface, value by value, is walked in test/scenario/test_validate_surface.py.
"""

from __future__ import annotations

import pytest

from eaob_teleop.cli.scenario import main

LAWS = ["force_position", "four_channel", "delayed_force_position", "passivity_pd", "acceleration_bilateral"]
KINDS = ["ieaob", "ieaob_zoh", "kfso", "momentum", "ndo", "nicosia", "rtob"]
MODELS = ["phantom_omni_2dof", "phantom_omni_3dof", "planar_2dof", "rotary_1dof", "urdf"]
JOINT_ENVS = ["hunt_crossley", "pulse", "raised_cosine", "spring_wall", "square_wave"]
OPERATORS = ["filtered_step", "sine", "rectified_sine", "impedance_hand"]

#: (scenario, --set overrides, the key the line names, words it must hold: the allowed names)
SINGLE_ARM = [
    ("thesis_3_7_sim1", ["model=planar2"], "model", MODELS),
    ("thesis_3_7_sim1", ["model_params={foo: 1}"], "model_params.foo", ["planar_2dof", "link_lengths", "theta"]),
    ("thesis_3_7_sim1", ["model_params.theta=[1]"], "model_params.theta", ["expected 2 values"]),
    ("thesis_3_7_sim1", ["model=urdf"], "model_params.urdf", ["required for model 'urdf'"]),
    ("thesis_3_7_sim1", ["type=bilat"], "type", ["bilateral", "single_arm"]),
    ("thesis_3_7_sim1", ["type={a: 1}"], "type", ["bilateral", "single_arm"]),
    ("thesis_3_7_sim1", ["bogus=1"], "bogus", ["controller", "desired", "environment", "estimators", "plant"]),
    ("thesis_3_7_sim1", ["plant=5"], "plant", ["expected a mapping"]),
    ("thesis_3_7_sim1", ["plant.thetaa=[1, 2]"], "plant.thetaa", ["q0", "qd0", "substeps", "theta", "vc", "vv"]),
    ("thesis_3_7_sim1", ["sensor=[1, 2]"], "sensor", ["expected a mapping"]),
    ("thesis_3_7_sim1", ["sensor.noise=1"], "sensor.noise", ["noise_var", "resolution"]),
    ("thesis_3_7_sim1", ["desired.0.sines.0.ampl=1"], "desired.0.sines.0.ampl", ["amp", "freq", "phase", "phase_pi"]),
    ("thesis_3_7_sim1", ["controller=5"], "controller", ["expected a mapping"]),
    ("thesis_3_7_sim1", ["controller.law=pid"], "controller.law", ["computed_torque"]),
    ("thesis_3_7_sim1", ["controller.Kq=1"], "controller.Kq", ["Kd", "Kp", "compensate_friction", "tau_max"]),
    ("thesis_3_7_sim1", ["environment.0.type=hunt_crosley"], "environment.0.type", JOINT_ENVS),
    ("thesis_3_7_sim1", ["environment.0.type=[1]"], "environment.0.type", JOINT_ENVS),
    ("thesis_3_7_sim1", ["environment.0.stiff=1"], "environment.0.stiff", ["stiffness", "position", "damping", "direction"]),
    ("thesis_3_7_sim1", ["estimators.ieaob1.kind=ieob"], "estimators.ieaob1.kind", KINDS),
    ("thesis_3_7_sim1", ["estimators.ieaob1.QQ=1"], "estimators.ieaob1.QQ", ["P0", "Q", "R", "x0", "order"]),
    ("thesis_3_7_sim1", ["estimators.ieaob1.contact={enabled: true, foo: 1}"], "estimators.ieaob1.contact.foo",
     ["q_te_free", "q_te_contact", "te_threshold"]),
    ("thesis_3_7_sim1", ["estimators.nicosia.K3=1"], "estimators.nicosia.K3", ["K1", "K2", "theta"]),
    ("thesis_3_7_sim1", ["estimators.rtob.loop=nope"], "estimators.rtob.loop", ["own", "ieaob1", "nicosia", "ndo"]),
    ("thesis_3_7_sim1", ["estimators.rtob.loop=[a]"], "estimators.rtob.loop", ["own", "ieaob1", "nicosia", "ndo"]),
    ("thesis_3_7_sim1", ["runner=5"], "runner", ["expected a mapping"]),
    ("thesis_3_7_sim1", ["runner.foo=1"], "runner.foo", ["divergence_bound", "merge_gap_s"]),
]

ESTIMATOR = [
    ("thesis_3_7_sim2", ["environment.0.type=pulsee"], "environment.0.type", JOINT_ENVS),
    ("thesis_3_7_sim2", ["environment.0.peek=1"], "environment.0.peek", ["peak", "period", "duty", "start"]),
    ("thesis_3_7_sim2", ["environment.0.period=0"], "environment.0.period", ["must be > 0"]),
    ("thesis_3_7_sim2", ["estimators.ieaob2.form=sqrt"], "estimators.ieaob2.form", ["standard", "ud"]),
    ("thesis_3_7_sim2", ["estimators.ieaob3.order=x"], "estimators.ieaob3.order", ["expected a number"]),
    ("thesis_5_3", ["estimators.ud_ieaob1.kind=ud"], "estimators.ud_ieaob1.kind", KINDS),
    ("thesis_5_3", ["estimators.ieaob1.xo=1"], "estimators.ieaob1.xo", ["x0", "P0", "Q", "R"]),
    ("thesis_3_8_4", ["environment.0.type=square"], "environment.0.type", JOINT_ENVS),
    ("thesis_3_8_4", ["environment.0.levell=1"], "environment.0.levell", ["level", "low", "period", "duty"]),
]

BILATERAL = [
    ("thesis_4_5_4_small_delay", ["model_params={foo: 1}"], "model_params.foo", ["link_lengths", "theta"]),
    ("thesis_4_5_4_small_delay", ["plant.master=5"], "plant.master", ["expected a mapping"]),
    ("thesis_4_5_4_small_delay", ["plant.master.foo=1"], "plant.master.foo", ["q0", "qd0", "theta", "vc", "vv"]),
    ("thesis_4_5_4_small_delay", ["plant.third={}"], "plant.third", ["master", "slave", "substeps"]),
    ("thesis_4_5_4_small_delay", ["sensor.master=5"], "sensor.master", ["expected a mapping"]),
    ("thesis_4_5_4_small_delay", ["sensor.slave.foo=1"], "sensor.slave.foo", ["noise_var", "resolution"]),
    ("thesis_4_5_4_small_delay", ["environment.0.type=hunt_crosley"], "environment.0.type",
     JOINT_ENVS + ["task_space_wall"]),
    ("thesis_4_5_4_small_delay", ["environment.0.stiff=1"], "environment.0.stiff",
     ["stiffness", "position", "damping", "direction"]),
    ("thesis_4_5_4_small_delay", ["environment.0=5"], "environment.0", ["expected a mapping with 'type'"]),
    ("thesis_4_5_4_small_delay", ["environment.0.direction=2"], "environment.0.direction", ["+1 or -1"]),
    ("thesis_4_3_4", ["environment.1.normall=[0, 1]"], "environment.1.normall",
     ["normal", "point", "stiffness", "damping", "contact_model", "exponent"]),
    ("thesis_4_3_4", ["environment.0={type: task_space_wall, normal: [1, 0]}"], "environment.0.point",
     ["missing required key"]),
    ("thesis_4_3_4", ["environment.0.contact_model=hc"], "environment.0.contact_model", ["linear", "hunt_crossley"]),
    ("thesis_4_5_4_small_delay", ["operator.type=sinus"], "operator.type", OPERATORS),
    ("thesis_4_5_4_small_delay", ["operator={amplitude: 1}"], "operator.type", OPERATORS),
    ("thesis_4_5_4_small_delay", ["operator.ampl=1"], "operator.ampl", ["amplitude", "freq", "phase", "space", "start"]),
    ("thesis_4_5_4_small_delay", ["operator.space=tsk"], "operator.space", ["joint", "task"]),
    ("thesis_4_5_4_small_delay", ["operator.freq={}"], "operator.freq", ["expected a number"]),
    ("thesis_4_3_4", ["operator.omega=-1"], "operator.omega", ["must be > 0"]),
    ("thesis_5_4_3", ["operator={type: impedance_hand}"], "operator.stiffness", ["required for impedance_hand"]),
    ("thesis_5_4_3", ["operator.hand=1"], "operator.hand",
     ["stiffness", "damping", "intended", "space", "force_limit"]),
    ("thesis_5_4_3", ["operator.intended=[1]"], "operator.intended.0", ["expected a mapping"]),
    ("thesis_5_4_3", ["operator.intended.0.sines.0.ampl=1"], "operator.intended.0.sines.0.ampl",
     ["amp", "freq", "phase", "phase_pi"]),
    ("thesis_5_4_3", ["operator.stiffness={}"], "operator.stiffness", ["expected a scalar or 2 values"]),
    ("thesis_4_5_4_small_delay", ["controller.type=pd"], "controller.type", LAWS),
    ("thesis_4_5_4_small_delay", ["controller.type={a: 1}"], "controller.type", LAWS),
    ("thesis_4_5_4_small_delay", ["controller.Kx=1"], "controller.Kx", ["K", "Km", "Pm", "variant", "tau_max"]),
    ("thesis_4_3_4", ["controller.master.Kx=1"], "controller.master.Kx", ["Kf", "Kfi", "Kp", "Kv"]),
    ("thesis_4_3_4", ["controller.slave.Kv=[1, 2, 3]"], "controller.slave.Kv", ["expected a scalar, 2 values"]),
    ("thesis_5_4_3", ["controller.variant=foo"], "controller.variant", ["pd", "pd_reflection", "printed"]),
    ("thesis_4_5_4_small_delay", ["channel.foo=1"], "channel.foo", ["backward", "forward"]),
    ("thesis_4_5_4_small_delay", ["channel.forward.foo=1"], "channel.forward.foo", ["delay", "loss", "reorder"]),
    ("thesis_4_5_4_small_delay", ["channel.forward.delay.type=unif"], "channel.forward.delay.type",
     ["constant", "uniform", "normal", "trace"]),
    ("thesis_4_5_4_small_delay", ["channel.backward.delay.foo=1"], "channel.backward.delay.foo", ["hold_s", "max", "min"]),
    ("thesis_4_5_4_small_delay", ["channel.forward.loss={type: x}"], "channel.forward.loss.type",
     ["none", "bernoulli", "gilbert_elliott"]),
    ("thesis_4_5_4_small_delay", ["estimators.third={kind: ieaob}"], "estimators.third", ["master", "slave"]),
    ("thesis_4_5_4_small_delay", ["estimators.slave.kind=x"], "estimators.slave.kind", KINDS),
    ("thesis_4_5_4_small_delay", ["estimators.master.QQ=1"], "estimators.master.QQ", ["P0", "Q", "R", "x0"]),
    ("thesis_4_3_4", ["estimators.master.order={}"], "estimators.master.order", ["expected a number"]),
    ("thesis_5_4_3_nicosia", ["estimators.slave.K3=1"], "estimators.slave.K3", ["K1", "K2"]),
]


def _run(tmp_path, capsys, name, sets):
    args = ["run", name, "--out", str(tmp_path / "out"), "--no-plots", "--no-bag", "--progress", "never"]
    for s in sets:
        args += ["--set", s]
    rc = main(args)
    return rc, capsys.readouterr().err


def _check(rc, err, key, words, tmp_path):
    assert rc == 2, err
    assert err.endswith("\n") and err.count("\n") == 1, f"not one line: {err!r}"
    prefix = f"eaob-scenario: configuration error: {key}: "
    assert err.startswith(prefix), f"expected {prefix!r}, got {err!r}"
    for w in words:
        assert w in err, f"{w!r} missing in {err!r}"
    for raw in ("__init__", "unexpected keyword", "positional argument", "Traceback", "object is not"):
        assert raw not in err, err
    assert not (tmp_path / "out").exists()


@pytest.mark.parametrize("name,sets,key,words", SINGLE_ARM, ids=[f"{c[0]}:{c[1][0]}" for c in SINGLE_ARM])
def test_single_arm_errors_are_one_line_naming_the_key_and_the_allowed_names(tmp_path, capsys, name, sets,
                                                                            key, words):
    _check(*_run(tmp_path, capsys, name, sets), key, words, tmp_path)


@pytest.mark.parametrize("name,sets,key,words", ESTIMATOR, ids=[f"{c[0]}:{c[1][0]}" for c in ESTIMATOR])
def test_estimator_scenario_errors_are_one_line_naming_the_key_and_the_allowed_names(tmp_path, capsys, name,
                                                                                    sets, key, words):
    _check(*_run(tmp_path, capsys, name, sets), key, words, tmp_path)


@pytest.mark.parametrize("name,sets,key,words", BILATERAL, ids=[f"{c[0]}:{c[1][0]}" for c in BILATERAL])
def test_bilateral_errors_are_one_line_naming_the_key_and_the_allowed_names(tmp_path, capsys, name, sets,
                                                                           key, words):
    _check(*_run(tmp_path, capsys, name, sets), key, words, tmp_path)


def test_the_urdf_model_names_its_keys(tmp_path, capsys):
    urdf = ["model=urdf", "model_params={urdf: no/such/robot.urdf}"]
    rc, err = _run(tmp_path, capsys, "thesis_3_7_sim1", urdf)
    _check(rc, err, "model_params.urdf", [f"no such file: {tmp_path.cwd() / 'no/such/robot.urdf'}"], tmp_path)
    assert err.count("'") % 2 == 0, err          # balanced quotes
    from eaob_teleop.models.urdf import PLANAR_2DOF_URDF

    for extra, key, words in [
        ("{estimated_links: [nope]}", "model_params.estimated_links", ["unknown link 'nope'", "link1", "link2"]),
        ("{tool_frame: nope}", "model_params.tool_frame", ["unknown frame 'nope'", "tip"]),
        ("{gravity: [0, 9.81]}", "model_params.gravity", ["expected 3 finite numbers"]),
        ("{links: [link2]}", "model_params.links", ["estimated_links", "gravity", "theta", "tool_frame", "urdf"]),
    ]:
        sets = ["model=urdf", f"model_params={{urdf: {PLANAR_2DOF_URDF}}}"]
        sets += [f"model_params.{k}={v}" for k, v in [extra.strip("{}").split(": ", 1)]]
        _check(*_run(tmp_path, capsys, "thesis_3_7_sim1", sets), key, words, tmp_path)


def test_a_message_spanning_lines_is_printed_as_one(tmp_path, capsys, monkeypatch):
    """Whatever a library puts in a ConfigError's text (pinocchio's parser, a trace reader), the
    CLI prints one line."""
    import eaob_teleop.scenario as scenario
    from eaob_teleop.errors import ConfigError

    def broken(*_a, **_k):
        raise ConfigError("model_params.urdf", "cannot build a pinocchio model:\n  line 3: bad tag\n")

    monkeypatch.setattr(scenario, "load_scenario", broken)
    assert main(["run", "thesis_3_7_sim1", "--out", str(tmp_path / "out")]) == 2
    err = capsys.readouterr().err
    assert err == ("eaob-scenario: configuration error: model_params.urdf: cannot build a pinocchio "
                   "model: line 3: bad tag\n")
