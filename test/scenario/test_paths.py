"""Paths in scenario files (a channel's delay trace, the URDF of ``model: urdf``) resolve against
the scenario file's own folder, for every consumer: the validator (load_scenario), the offline
runner (eaob-scenario run), what the nodes and replay build (assemble, from the scenario.yaml a
run or a recorded session holds), whatever the working directory. A path given by ``--set``
resolves against the working directory. The loader makes them absolute once
(``scenario.load.resolve_paths``), so nothing downstream resolves them again."""

from __future__ import annotations

import json
import shutil
from pathlib import Path

import pytest
import yaml

from eaob_teleop.cli.scenario import main
from eaob_teleop.errors import ConfigError
from eaob_teleop.models.urdf import PLANAR_2DOF_URDF
from eaob_teleop.scenario import assemble, find_scenario, load_scenario, load_yaml

URDF = Path(PLANAR_2DOF_URDF)
RUN = ["--no-plots", "--no-bag", "--progress", "never", "--quiet"]


def _urdf_arm(data: dict, urdf: str) -> dict:
    """A planar scenario on the URDF arm, with observers that take the model's own theta."""
    data["model"] = "urdf"
    data["model_params"] = {"urdf": urdf, "estimated_links": ["link2"]}
    plant = data["plant"]
    for p in (plant, plant.get("master") or {}, plant.get("slave") or {}):
        p.pop("theta", None)                      # the truth: the URDF's inertias
    return data


@pytest.fixture
def world(tmp_path):
    """A scenario folder (tmp/project/scenarios) with a URDF and a trace next to it, and another
    working directory (tmp/elsewhere)."""
    project = tmp_path / "project"
    (project / "robots").mkdir(parents=True)
    (project / "scenarios" / "traces").mkdir(parents=True)
    shutil.copy(URDF, project / "robots" / "arm.urdf")
    (project / "scenarios" / "traces" / "wan.txt").write_text(
        "# time delay\n0.0 0.05\n0.02 0.08\n0.04 0.06\n", encoding="utf-8")
    single = _urdf_arm(load_yaml(find_scenario("thesis_3_7_sim1")), "../robots/arm.urdf")
    single["estimators"] = {"rtob": single["estimators"]["rtob"]}
    del single["estimators"]["rtob"]["theta"]
    bilateral = _urdf_arm(load_yaml(find_scenario("thesis_4_5_4_small_delay")), "../robots/arm.urdf")
    bilateral["channel"]["forward"]["delay"] = {"type": "trace", "file": "traces/wan.txt"}
    bilateral["estimators"] = {side: {"kind": "rtob", "cutoff": 500.0} for side in ("master", "slave")}
    files = {}
    for name, data in (("single", single), ("bilateral", bilateral)):
        files[name] = project / "scenarios" / f"{name}.yaml"
        files[name].write_text(yaml.safe_dump(data, sort_keys=False), encoding="utf-8")
    elsewhere = tmp_path / "elsewhere"
    elsewhere.mkdir()
    return project, files, elsewhere


def test_the_validator_resolves_against_the_scenario_folder(world, monkeypatch):
    project, files, elsewhere = world
    monkeypatch.chdir(elsewhere)
    cfg = load_scenario(files["bilateral"])
    assert cfg.data["model_params"]["urdf"] == str(project / "robots" / "arm.urdf")
    assert cfg.data["channel"]["forward"]["delay"]["file"] == str(project / "scenarios" / "traces" / "wan.txt")
    single = load_scenario(files["single"])
    assert single.data["model_params"]["urdf"] == str(project / "robots" / "arm.urdf")
    assert single.build_model().n_theta == 10
    # by a relative path to the file, too
    monkeypatch.chdir(project)
    assert load_scenario("scenarios/bilateral.yaml").data == cfg.data


@pytest.mark.parametrize("kind", ["single", "bilateral"])
def test_the_runner_finds_the_files_from_another_working_directory(world, monkeypatch, kind):
    project, files, elsewhere = world
    monkeypatch.chdir(elsewhere)
    out = elsewhere / "out"
    assert main(["run", str(files[kind]), "--set", "duration_s=0.15", "--out", str(out), *RUN]) == 0
    m = json.loads((out / "metrics.json").read_text(encoding="utf-8"))
    assert m["stable"] is True and m["model"] == "urdf"
    if kind == "bilateral":                 # the trace's delays, not a default
        assert m["channel"]["forward"]["delay_min"] == pytest.approx(0.05)
        assert m["channel"]["forward"]["delay_max"] == pytest.approx(0.08)


def test_the_resolved_copy_works_wherever_it_is_read(world, monkeypatch, tmp_path):
    """What a run writes (DIR/scenario.yaml; a recorded session's bags/<s>/scenario.yaml is the
    same text) holds absolute paths: the nodes and replay load it from its own folder, in which
    neither the URDF nor the trace is."""
    project, files, elsewhere = world
    monkeypatch.chdir(elsewhere)
    out = elsewhere / "session"
    assert main(["run", str(files["bilateral"]), "--set", "duration_s=0.02", "--out", str(out), *RUN]) == 0
    third = tmp_path / "third"
    third.mkdir()
    monkeypatch.chdir(third)
    copy = load_scenario(out / "scenario.yaml")
    assert copy.data == load_scenario(files["bilateral"], ["duration_s=0.02"]).data
    model = copy.build_model()
    link = assemble.build_link(copy)
    assert link.forward.delay_model.bounds == (0.05, 0.08)
    assert set(assemble.build_devices(copy, model=model)) == {"master", "slave"}


def test_an_override_path_resolves_against_the_working_directory(world, monkeypatch):
    project, files, elsewhere = world
    (elsewhere / "mine.txt").write_text("0.0 0.11\n", encoding="utf-8")
    monkeypatch.chdir(elsewhere)
    cfg = load_scenario(files["bilateral"], ["channel.backward.delay={type: trace, file: mine.txt}"])
    assert cfg.data["channel"]["backward"]["delay"]["file"] == str(elsewhere / "mine.txt")
    assert cfg.data["channel"]["forward"]["delay"]["file"] == str(project / "scenarios" / "traces" / "wan.txt")
    assert assemble.build_link(cfg).backward.delay_model.bounds == (0.11, 0.11)


def test_a_missing_file_names_the_key_and_the_resolved_path(world, monkeypatch, capsys):
    """The URDF's message had an unbalanced quote (``no such file and not URDF XML: 'x.urdf``) and
    named the path as written; now the key and the path it resolved to."""
    project, files, elsewhere = world
    monkeypatch.chdir(elsewhere)
    data = load_yaml(files["single"])
    data["model_params"]["urdf"] = "../robots/missing.urdf"
    bad = project / "scenarios" / "missing_urdf.yaml"
    bad.write_text(yaml.safe_dump(data), encoding="utf-8")
    want = f"model_params.urdf: no such file: {project / 'robots' / 'missing.urdf'}"
    with pytest.raises(ConfigError) as info:
        load_scenario(bad)
    assert str(info.value) == want and info.value.key == "model_params.urdf"
    assert main(["run", str(bad)]) == 2
    err = capsys.readouterr().err
    assert err == f"eaob-scenario: configuration error: {want}\n"
    data = load_yaml(files["bilateral"])
    data["channel"]["forward"]["delay"]["file"] = "traces/none.txt"
    bad.write_text(yaml.safe_dump(data), encoding="utf-8")
    with pytest.raises(ConfigError, match=r"^channel\.forward\.delay\.file: cannot read trace: No such file") as info:
        load_scenario(bad)
    assert f"(got {str(project / 'scenarios' / 'traces' / 'none.txt')!r})" in str(info.value)


def test_urdf_xml_text_and_absolute_paths_stay_as_written(world, monkeypatch):
    project, files, elsewhere = world
    monkeypatch.chdir(elsewhere)
    data = load_yaml(files["single"])
    xml = URDF.read_text(encoding="utf-8")
    data["model_params"]["urdf"] = xml
    from eaob_teleop.scenario import Scenario

    assert Scenario.from_dict(data, path=files["single"]).data["model_params"]["urdf"] == xml
    data["model_params"]["urdf"] = str(URDF)
    assert Scenario.from_dict(data, path=files["single"]).data["model_params"]["urdf"] == str(URDF)
