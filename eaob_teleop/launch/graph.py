"""The graph's processes: which node executables run, with which ROS arguments, per site and per
configuration. ONE definition, used by scripts/run_*.sh (through :mod:`eaob_teleop.launch.cli`),
the graph benchmarks and the tests.

A :class:`Proc` is one process: its start name (the exit policy and the log prefix go by it), the
fully qualified nodes it runs, and its argv (the executable first, found on PATH). A composed
process is ``site --node KIND --ros-args ARGS ...``, every node with the very arguments of its
separate process (eaob_teleop.nodes.site). Compositions of the whole graph
(:data:`COMPOSITIONS`): "separate" (one process per node), "composed" (each site's device,
observer and controller in one ``site`` process), "all" (every node in one ``site`` process),
"split" (``recorder+relay`` pinned to CPU 1, ``sim+sites`` to CPU 0; unpinned on one CPU).
Start order: the subscribers first (recorder, relay, master site, slave site), the simulator last.

Why: the scripts, the benchmarks and the tests must start the same graph; one list makes it so.
"""

from __future__ import annotations

import contextlib
import functools
import io
import os
from pathlib import Path
from typing import NamedTuple

from ..errors import EaobError

__all__ = ["COMPOSITIONS", "CONFIG_DIR", "MODES", "LaunchError", "Proc", "device_fit", "graph_processes",
           "recorder_processes", "relay_processes", "site_processes"]

#: the repository's node parameter files (config/nodes)
CONFIG_DIR = Path(__file__).resolve().parents[2] / "config" / "nodes"
#: the whole graph's compositions (run_all.sh: default, --composed [sites], --composed all|split)
COMPOSITIONS = ("separate", "composed", "all", "split")
MODES = ("realtime", "lockstep")
SIDES = ("master", "slave")


class Proc(NamedTuple):
    """One process of the graph: start ``name``, the fully qualified ``nodes`` it runs, ``argv``."""

    name: str
    nodes: tuple[str, ...]
    argv: tuple[str, ...]


class LaunchError(EaobError, RuntimeError):
    """The graph cannot be composed (e.g. its scenario does not load); the message says why."""


Node = tuple[str, list[str]]          # (kind, ROS arguments after --ros-args)


def _sim_time(mode: str) -> list[str]:
    """``use_sim_time`` for every node but phantom_sim in lockstep."""
    if mode not in MODES:
        raise ValueError(f"mode {mode!r}: one of {', '.join(MODES)}")
    return ["-p", "use_sim_time:=true"] if mode == "lockstep" else []


@functools.lru_cache(maxsize=8)
def _joint_names(scenario: str) -> tuple[str, ...]:
    """The scenario's model's joint names (its physical joints: joint1, joint3 for the 2-DOF
    Phantom); what loading it says on stderr is not shown (the nodes that load it say it)."""
    from ..scenario import load_scenario

    try:
        with contextlib.redirect_stderr(io.StringIO()):
            return tuple(load_scenario(scenario).build_model().joint_names)
    except Exception as exc:                 # noqa: BLE001 - any failure: the scenario does not load
        raise LaunchError(f"scenario {scenario} does not load") from exc


def device_fit(scenario: str, device_yaml) -> list[str]:
    """The ``-p`` overrides that fit a device parameter file to the scenario's model (none when
    the file names the model's joints): joint_names = the model's, and, when the joint count
    differs, the file's first torque_limits / damping entries for every joint. Raises LaunchError
    if the scenario does not load."""
    import yaml

    names = _joint_names(scenario)
    with open(device_yaml, encoding="utf-8") as fh:
        p = next(iter(yaml.safe_load(fh).values()))["ros__parameters"]
    if tuple(p["joint_names"]) == names:
        return []
    out = ["-p", "joint_names:=[" + ",".join(names) + "]"]
    if len(p["joint_names"]) == len(names):
        return out
    n = len(names)
    f = lambda v: "[" + ",".join([repr(float(v))] * n) + "]"  # noqa: E731
    return out + ["-p", f"torque_limits:={f(p['torque_limits'][0])}", "-p", f"damping:={f(p['damping'][0])}"]


def site_nodes(side: str, scenario: str, mode: str = "realtime", config_dir=CONFIG_DIR,
               key_file: str | None = None) -> list[Node]:
    """Device, observer and controller of one site in /SIDE. The observer's model and estimator
    are the scenario's estimators.SIDE entry; config/nodes/observer_SIDE.yaml is not passed.
    ``key_file``: the session key file every one of them signs and checks with (auth_key_file)."""
    c, st = config_dir, [*_sim_time(mode), *(["-p", f"auth_key_file:={key_file}"] if key_file else [])]
    return [
        ("device", ["--params-file", f"{c}/device_{side}.yaml", "-r", f"__ns:=/{side}",
                    *device_fit(scenario, f"{c}/device_{side}.yaml"), *st]),
        ("observer", ["-r", f"__ns:=/{side}", "-p", f"role:={side}", "-p", f"scenario:={scenario}", *st]),
        ("controller", ["--params-file", f"{c}/controller_{side}.yaml", "-r", f"__ns:=/{side}",
                        "-p", f"scenario:={scenario}", *st,
                        *(["-p", "lockstep_wait_relay:=true"] if mode == "lockstep" else [])]),
    ]


def side_sim_node(side: str, scenario: str, mode: str = "realtime", config_dir=CONFIG_DIR) -> Node:
    """phantom_sim of one side in /SIDE (realtime: run_SIDE.sh --sim)."""
    return ("phantom_sim", ["--params-file", f"{config_dir}/phantom_sim.yaml", "-r", f"__ns:=/{side}",
                            "-p", f"role:={side}", "-p", f"scenario:={scenario}", "-p", f"mode:={mode}"])


def sim_node(scenario: str, mode: str = "realtime", record: bool = True, max_steps: int | None = None,
             config_dir=CONFIG_DIR) -> Node:
    """phantom_sim for both devices; its first sample (lockstep: step 0) only once the graph is
    up, the relay and (``record``) the recorder included. ``max_steps``: stop after that many."""
    steps = [] if max_steps is None else ["-p", f"max_steps:={int(max_steps)}"]
    return ("phantom_sim", ["--params-file", f"{config_dir}/phantom_sim.yaml", "-p", f"scenario:={scenario}",
                            "-p", f"mode:={mode}", *steps, "-p", "realtime_wait_graph:=true",
                            "-p", "lockstep_wait_graph:=true",
                            "-p", f"lockstep_wait_recorder:={'true' if record else 'false'}"])


def relay_node(scenario: str, mode: str = "realtime", config_dir=CONFIG_DIR) -> Node:
    return ("delay_relay", ["--params-file", f"{config_dir}/delay_relay.yaml", "-p", f"scenario:={scenario}",
                            *_sim_time(mode)])


def recorder_node(bag_dir, session: str | None, mode: str = "realtime") -> Node:
    return ("recorder", ["-p", f"bag_dir:={bag_dir}", *(["-p", f"session:={session}"] if session else []),
                         *_sim_time(mode)])


def _fq(kind: str, args: list[str]) -> str:
    ns = next((a.split(":=", 1)[1] for a in args if a.startswith("__ns:=")), "")
    return f"{ns}/{kind}"


def _separate(name: str, node: Node) -> Proc:
    kind, args = node
    return Proc(name, (_fq(kind, args),), (kind, "--ros-args", *args))


def _composed(name: str, nodes: list[Node], cpus: str | None = None) -> Proc:
    argv = ["site", *([] if cpus is None else ["--cpus", cpus])]
    for kind, args in nodes:
        argv += ["--node", kind, "--ros-args", *args]
    return Proc(name, tuple(_fq(k, a) for k, a in nodes), tuple(argv))


def usable_cpus() -> int:
    """CPUs this process may run on (what ``nproc`` says)."""
    try:
        return len(os.sched_getaffinity(0))
    except (AttributeError, OSError):
        return os.cpu_count() or 1


def graph_processes(composition: str = "separate", scenario: str = "phantom_3dof_delayed", *,
                    mode: str = "realtime", bag_dir="bags", session: str | None = None,
                    record: bool = True, max_steps: int | None = None, config_dir=CONFIG_DIR,
                    key_file: str | None = None) -> list[Proc]:
    """The whole bilateral graph (run_all.sh): recorder (``record``), delay_relay, both sites and
    phantom_sim for both devices, in ``composition`` (:data:`COMPOSITIONS`), in start order."""
    if composition not in COMPOSITIONS:
        raise ValueError(f"graph composition {composition!r}: one of {', '.join(COMPOSITIONS)}")
    io = [*([recorder_node(bag_dir, session, mode)] if record else []), relay_node(scenario, mode, config_dir)]
    sites = {side: site_nodes(side, scenario, mode, config_dir, key_file) for side in SIDES}
    sim = sim_node(scenario, mode, record, max_steps, config_dir)
    if composition == "all":
        return [_composed("all", [*io, *sites["master"], *sites["slave"], sim])]
    if composition == "split":
        pin = usable_cpus() >= 2
        return [_composed("recorder+relay", io, "1" if pin else None),
                _composed("sim+sites", [*sites["master"], *sites["slave"], sim], "0" if pin else None)]
    out = [_separate(kind, (kind, args)) for kind, args in io]
    for side, nodes in sites.items():
        if composition == "composed":
            out.append(_composed(f"{side}/site", nodes))
        else:
            out += [_separate(f"{side}/{kind}", (kind, args)) for kind, args in nodes]
    return [*out, _separate("phantom_sim", sim)]


def site_processes(side: str, scenario: str = "phantom_3dof_delayed", *, mode: str = "realtime",
                   composed: bool = False, sim: bool = False, config_dir=CONFIG_DIR,
                   key_file: str | None = None) -> list[Proc]:
    """One site in /SIDE (run_SIDE.sh): device, observer, controller, one process each or
    (``composed``) one ``site`` process; ``sim``: this side's realtime phantom_sim too (started
    first, or in the composed process last)."""
    if side not in SIDES:
        raise ValueError(f"side {side!r}: one of {', '.join(SIDES)}")
    nodes = site_nodes(side, scenario, mode, config_dir, key_file)
    simn = [side_sim_node(side, scenario, mode, config_dir)] if sim else []
    if composed:
        return [_composed(f"{side}/site", [*nodes, *simn])]
    return [_separate(f"{side}/{k}", (k, a)) for k, a in [*simn, *nodes]]


def relay_processes(scenario: str = "phantom_3dof_delayed", *, mode: str = "realtime",
                    config_dir=CONFIG_DIR) -> list[Proc]:
    """The delay relay alone (run_relay.sh)."""
    return [_separate("delay_relay", relay_node(scenario, mode, config_dir))]


def recorder_processes(bag_dir="bags", session: str | None = None, *, mode: str = "realtime") -> list[Proc]:
    """The recorder alone (run_recorder.sh); no ``session``: the recorder's own default name."""
    return [_separate("recorder", recorder_node(bag_dir, session, mode))]
