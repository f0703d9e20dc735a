"""``python -m eaob_teleop.launch SCRIPT [ARGS...]``: scripts/SCRIPT.sh (run_all, run_master,
run_slave, run_relay, run_recorder), with the options, messages and exit statuses their headers
and README "Running the nodes" document: 0 on Ctrl-C / SIGTERM / the end of --duration with every
process stopped cleanly, 1 on a failure or a degraded session, 2 on a usage error.

Why: the scripts stay the entry points users know; the graph and its supervision live in Python.
"""

from __future__ import annotations

import datetime
import os
import subprocess
import sys
from pathlib import Path

from .graph import CONFIG_DIR, LaunchError, graph_processes, recorder_processes, relay_processes, site_processes
from .hosts import Hosts, can_make_namespaces, two_host_processes
from .supervise import Supervisor

ROOT = Path(__file__).resolve().parents[2]
DEFAULT_SCENARIO = "phantom_3dof_delayed"

USAGE = {
    "run_all": "[SCENARIO] [--lockstep|--realtime] [--composed [sites|all|split]] [--duration S] "
               "[--bag-dir DIR] [--session NAME] [--no-record] [--key-file FILE]",
    "run_master": "[--sim] [--realtime|--lockstep] [--composed] [--scenario NAME] [--duration S] "
                  "[--key-file FILE]",
    "run_slave": "[--sim] [--realtime|--lockstep] [--composed] [--scenario NAME] [--duration S] "
                 "[--key-file FILE]",
    "run_relay": "[--realtime|--lockstep] [--scenario NAME] [--duration S]",
    "run_recorder": "[--realtime|--lockstep] [--bag-dir DIR] [--session NAME] [--duration S]",
    "run_two_hosts": "[--realtime|--lockstep] [--composed] [--scenario NAME] [--duration S] "
                     "[--bag-dir DIR] [--session NAME] [--no-record] [--key-file FILE]",
}
#: the options that take a value, per script
VALUED = {"run_all": ("--duration", "--bag-dir", "--session", "--key-file"),
          "run_master": ("--scenario", "--duration", "--key-file"),
          "run_slave": ("--scenario", "--duration", "--key-file"),
          "run_relay": ("--scenario", "--duration"), "run_recorder": ("--bag-dir", "--session", "--duration"),
          "run_two_hosts": ("--scenario", "--duration", "--bag-dir", "--session", "--key-file")}
FLAGS = {"run_all": ("--realtime", "--lockstep", "--composed", "--no-record"),
         "run_master": ("--sim", "--realtime", "--lockstep", "--composed"),
         "run_slave": ("--sim", "--realtime", "--lockstep", "--composed"),
         "run_relay": ("--realtime", "--lockstep"), "run_recorder": ("--realtime", "--lockstep"),
         "run_two_hosts": ("--realtime", "--lockstep", "--composed", "--no-record")}


class _Exit(Exception):
    def __init__(self, code: int) -> None:
        self.code = code


def _usage_error(sup: Supervisor, script: str, msg: str):
    sup.log(msg)
    print(f"usage: {script}.sh {USAGE[script]}", file=sys.stderr)
    raise _Exit(2)


def parse(script: str, args: list[str], sup: Supervisor) -> dict:
    """The script's options as its bash parser read them (the last of --realtime / --lockstep
    wins; run_all: a bare word is the scenario, ``--composed`` takes an optional sites|all|split)."""
    o = {"mode": "realtime", "scenario": DEFAULT_SCENARIO, "duration": "0", "bag_dir": str(ROOT / "bags"),
         "session": "", "record": True, "composed": False, "composition": "separate", "sim": False,
         "key_file": ""}
    i = 0
    while i < len(args):
        a = args[i]
        if a in ("-h", "--help"):
            print(f"usage: {script}.sh {USAGE[script]}")
            raise _Exit(0)
        if a in VALUED[script]:
            if i + 1 >= len(args):
                _usage_error(sup, script, f"{a} needs a value")
            o[a[2:].replace("-", "_")] = args[i + 1]
            i += 1
        elif a in FLAGS[script]:
            if a in ("--realtime", "--lockstep"):
                o["mode"] = a[2:]
            elif a == "--no-record":
                o["record"] = False
            elif a == "--sim":
                o["sim"] = True
            else:                                            # --composed
                o["composed"], o["composition"] = True, "composed"
                nxt = args[i + 1] if i + 1 < len(args) else ""
                if script == "run_all" and nxt in ("sites", "all", "split"):
                    o["composition"] = "composed" if nxt == "sites" else nxt
                    i += 1
        elif script == "run_all" and not a.startswith("-"):
            o["scenario"] = a
        else:
            _usage_error(sup, script, f"unknown {'option' if script == 'run_all' else 'argument'}: {a}")
        i += 1
    return o


def save_scenario(sup: Supervisor, scenario: str, bag_dir: str, session: str) -> None:
    """The resolved scenario -> BAG_DIR/SESSION/scenario.yaml (scripts/_save_scenario.py); refuses
    a session directory that already holds a bag, as the recorder would."""
    d = Path(f"{bag_dir}/{session}")
    if (d / "metadata.yaml").exists() or any(d.glob("*.mcap")):
        sup.log(f"FAILED: {bag_dir}/{session} already holds a bag; choose another --session or --bag-dir")
        raise _Exit(1)
    d.mkdir(parents=True, exist_ok=True)
    params = [str(CONFIG_DIR / f) for f in ("phantom_sim.yaml", "delay_relay.yaml", "controller_master.yaml",
                                            "controller_slave.yaml")]
    rc = subprocess.run([sys.executable, str(ROOT / "scripts" / "_save_scenario.py"), scenario,
                         f"{bag_dir}/{session}/scenario.yaml", *params], env=sup.env).returncode
    if rc != 0:
        sup.log(f"FAILED: cannot save scenario {scenario} to {bag_dir}/{session}/scenario.yaml")
        raise _Exit(1)
    sup.log(f"scenario saved to {bag_dir}/{session}/scenario.yaml")


def _processes(script: str, o: dict, sup: Supervisor) -> list:
    """Log the session line, save the scenario when recording (run_all), and compose the graph."""
    domain = os.environ.get("ROS_DOMAIN_ID") or "0"
    if script == "run_all":
        comp = f", composed {'sites' if o['composition'] == 'composed' else o['composition']}" if o["composed"] else ""
        sup.log(f"scenario {o['scenario']}, {o['mode']}{comp}, duration {o['duration']} s (0 = until Ctrl-C), "
                f"ROS_DOMAIN_ID={domain}")
        session = None
        if o["record"]:
            session = _session(o)
            save_scenario(sup, o["scenario"], o["bag_dir"], session)
        return graph_processes(o["composition"], o["scenario"], mode=o["mode"], bag_dir=o["bag_dir"],
                               session=session, record=o["record"], key_file=_key_file(o, sup))
    if script in ("run_master", "run_slave"):
        side = script[4:]
        if o["sim"] and o["mode"] == "lockstep":
            _usage_error(sup, script, "--sim with --lockstep: the lockstep simulator serves both sides; "
                                      "use run_all.sh --lockstep")
        sup.log(f"site /{side}, {o['mode']}{', composed' if o['composed'] else ''}, scenario {o['scenario']}, "
                f"ROS_DOMAIN_ID={domain}")
        return site_processes(side, o["scenario"], mode=o["mode"], composed=o["composed"], sim=o["sim"],
                              key_file=_key_file(o, sup))
    if script == "run_relay":
        return relay_processes(o["scenario"], mode=o["mode"])
    if script == "run_two_hosts":
        return _two_host_processes(o, sup, domain)
    return recorder_processes(o["bag_dir"], o["session"] or None, mode=o["mode"])


def _session(o: dict) -> str:
    """--session, else session_<UTC time> (the recorder's default too)."""
    return o["session"] or datetime.datetime.now(datetime.timezone.utc).strftime("session_%Y%m%d_%H%M%S")


def _key_file(o: dict, sup: Supervisor) -> str | None:
    """--key-file as an absolute path, checked before any node starts (None: not given)."""
    if not o["key_file"]:
        return None
    from ..network.auth import load_key

    path = str(Path(o["key_file"]).resolve())
    try:
        _, warnings = load_key(path)
    except ValueError as exc:
        raise LaunchError(str(exc)) from None
    for w in warnings:
        sup.log(f"warning: {w}")
    sup.log(f"teleop packets, torque commands and the safety services authenticated with {path}")
    return path


def _two_host_processes(o: dict, sup: Supervisor, domain: str) -> list:
    """run_two_hosts: make the hosts (removed by :func:`main` through ``sup.cleanups``), save the scenario
    into each host's recording, the graph-up probe on the relay host (it sees every node)."""
    ok, why = can_make_namespaces()
    if not ok:
        raise LaunchError(f"two hosts on this machine need network namespaces: {why}")
    hosts = Hosts().create()

    def remove() -> None:
        hosts.remove()
        sup.log("hosts removed")
    sup.cleanups.append(remove)
    sup.log(f"hosts {', '.join(f'{h} ({hosts.ns(h)})' for h in hosts.hosts)}, links "
            + ", ".join(f"{a} {hosts.address(a, b)} - {b} {hosts.address(b, a)}" for a, b in hosts.links)
            + f"; scenario {o['scenario']}, {o['mode']}, duration {o['duration']} s, ROS_DOMAIN_ID={domain}")
    session = None
    if o["record"]:
        session = _session(o)
        for h in hosts.hosts:
            save_scenario(sup, o["scenario"], f"{o['bag_dir']}/{h}", session)
    sup.probe_prefix = hosts.prefix("relay")
    return two_host_processes(hosts, o["scenario"], mode=o["mode"], bag_dir=o["bag_dir"], session=session,
                              record=o["record"], composed=o["composed"], key_file=_key_file(o, sup))


def main(argv: list[str] | None = None) -> int:
    argv = sys.argv[1:] if argv is None else argv
    if not argv or argv[0] not in USAGE:
        print(f"usage: python -m eaob_teleop.launch {{{','.join(USAGE)}}} [ARGS...]", file=sys.stderr)
        return 2
    script, args = argv[0], argv[1:]
    sup = Supervisor(script)
    sup.install_signal_handlers()
    try:
        return _run(script, args, sup)
    finally:                                  # after every child stopped (supervise / stop_all)
        for release in reversed(sup.cleanups):
            release()


def _run(script: str, args: list[str], sup: Supervisor) -> int:
    try:
        o = parse(script, args, sup)
        try:
            procs = _processes(script, o, sup)
        except LaunchError as exc:
            sup.log(f"FAILED: {exc}")
            return 1
        for p in procs:
            if sup.reason:                     # a signal during the start: stop what is started
                break
            try:
                sup.start(p)
            except LaunchError as exc:
                sup.log(f"FAILED: {exc}")
                sup.stop_all()
                return 1
        return sup.supervise(o["duration"])
    except _Exit as e:
        return e.code
