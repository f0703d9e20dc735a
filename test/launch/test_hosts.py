"""Master and slave on two hosts (eaob_teleop/launch/hosts.py, scripts/run_two_hosts.sh): network
namespaces of this machine joined by veth links (master - relay - slave), DDS across them.

- the namespaces hold their loopback and their veth ends only, are addressed inside only, and are
  removed however the run ends (also when the body raises);
- lockstep across hosts, authenticated (--key-file), with a stranger on the relay host sending
  plausible forgeries (an unsigned torque command to the slave device, an unsigned and a
  wrongly signed packet and a replayed one to the slave controller; test/launch/stranger.py):
  the session recorded on the relay host equals the offline runner bit for bit (every estimate
  field, torque, state, encoder sample), the /clock and the step handshake crossing the links,
  every packet and command signed, every forgery refused and counted; each host's bag holds what
  that host sees;
- realtime across hosts with the master's link cut for 2 s in the middle: both controllers leave
  the coupling for their safe torque while it is down (the bags say when: the controllers'
  ``last_disengaged_at_s`` / ``last_engaged_at_s`` on /diagnostics), re-engage by themselves once
  fresh packets arrive, nothing crashes, both devices stay within the joint range.

Skipped (with the reason) where namespaces cannot be made: not root, no ``ip``.
"""

from __future__ import annotations

import json
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import numpy as np
import pytest
import yaml

from eaob_teleop.launch.hosts import HOSTS, Hosts, can_make_namespaces, sweep_stale, two_host_processes
from eaob_teleop.scenario import load_scenario

ROOT = Path(__file__).resolve().parents[2]
sys.path.insert(0, str(ROOT / "test" / "integration"))
from lockstep_reference import bag_messages as _messages, max_differences, offline_with_estimates  # noqa: E402

OK, WHY = can_make_namespaces()
needs_ns = pytest.mark.skipif(not OK, reason=f"no network namespaces here: {WHY}")
SIDES = ("master", "slave")


def _ns_names() -> set[str]:
    out = subprocess.run(["ip", "netns", "list"], capture_output=True, text=True).stdout
    return {line.split()[0] for line in out.splitlines() if line.split()}


@needs_ns
def test_hosts_are_namespaces_joined_by_veth_links_only():
    before = _ns_names()
    root_links = subprocess.run(["ip", "-o", "link"], capture_output=True, text=True).stdout
    with Hosts() as h:
        assert {h.ns(x) for x in HOSTS} <= _ns_names()
        assert sorted(h.interfaces("master")) == sorted(["lo", h.dev("master", "relay")])
        assert sorted(h.interfaces("relay")) == sorted(["lo", h.dev("relay", "master"), h.dev("relay", "slave")])
        assert sorted(h.interfaces("slave")) == sorted(["lo", h.dev("slave", "relay")])
        # the private addresses exist inside only; the root namespace has none of the links
        assert h.address("master", "relay") == "10.231.0.1" and h.address("slave", "relay") == "10.231.1.2"
        addrs = subprocess.run(["ip", "-n", h.ns("relay"), "-o", "addr"], capture_output=True, text=True).stdout
        assert "10.231.0.2/24" in addrs and "10.231.1.1/24" in addrs
        assert subprocess.run(["ip", "-o", "link"], capture_output=True, text=True).stdout == root_links
        assert h.env("master") == {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}
        # a cut and restored link gets its multicast route back (going down removed it)
        routes = lambda: subprocess.run(["ip", "-n", h.ns("master"), "route"], capture_output=True,  # noqa: E731
                                        text=True).stdout
        assert f"224.0.0.0/4 dev {h.dev('master', 'relay')}" in routes()
        h.set_link("master", "relay", up=False)
        assert "224.0.0.0/4" not in routes()
        h.set_link("master", "relay", up=True)
        assert f"224.0.0.0/4 dev {h.dev('master', 'relay')}" in routes()
    assert _ns_names() == before
    # removed when the body raises too
    with pytest.raises(RuntimeError):
        with Hosts() as h:
            made = {h.ns(x) for x in HOSTS}
            raise RuntimeError("a failing test")
    assert not made & _ns_names()


@needs_ns
def test_a_killed_runs_namespaces_are_swept():
    dead = 999999                            # no such pid (pid_max is below it here)
    assert not os.path.exists(f"/proc/{dead}")
    h = Hosts(tag=f"eaob{dead}")
    h.create()
    try:
        assert h.ns("relay") in _ns_names()
        assert set(sweep_stale()) >= {h.ns(x) for x in HOSTS}
        assert not {h.ns(x) for x in HOSTS} & _ns_names()
    finally:
        h.remove()


def test_the_two_host_graph():
    """Without making anything: which process runs where (the namespaces are only named)."""
    h = Hosts(tag="eaob1")
    procs = two_host_processes(h, "thesis_5_4_3", mode="lockstep", bag_dir="/B", session="s")
    where = {p.name: p.argv[3] for p in procs}
    assert where["relay:phantom_sim"] == where["relay:delay_relay"] == "eaob1_relay"
    assert where["master:master/controller"] == "eaob1_master" and where["slave:slave/device"] == "eaob1_slave"
    assert [p.nodes[0] for p in procs if p.name.endswith(":recorder")] == [
        "/master/recorder", "/recorder", "/slave/recorder"]
    assert procs[-1].name == "relay:phantom_sim"
    rt = two_host_processes(h, "thesis_5_4_3", mode="realtime", bag_dir="/B", session="s", composed=True)
    assert [p.name for p in rt if "phantom_sim" in " ".join(p.argv)] == ["master:master/site", "slave:slave/site"]


def _launch(tmp_path, *args) -> subprocess.Popen:
    env = dict(os.environ)
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    env["ROS_DOMAIN_ID"] = str(60 + os.getpid() % 40)
    log = open(tmp_path / "two_hosts.log", "wb")
    return subprocess.Popen(["bash", str(ROOT / "scripts" / "run_two_hosts.sh"), *args, "--bag-dir",
                             str(tmp_path / "bags"), "--session", "s"], env=env, stdout=log,
                            stderr=subprocess.STDOUT, start_new_session=True)


def _stop(proc, tmp_path, timeout=60.0) -> str:
    if proc.poll() is None:
        os.killpg(proc.pid, signal.SIGINT)
    try:
        rc = proc.wait(timeout=timeout)
    except subprocess.TimeoutExpired:
        os.killpg(proc.pid, signal.SIGKILL)
        rc = proc.wait()
    text = (tmp_path / "two_hosts.log").read_text(errors="replace")
    assert rc == 0, text[-3000:]
    return text


def _wait_for(tmp_path, proc, needle: str, timeout: float) -> None:
    t_end = time.monotonic() + timeout
    while time.monotonic() < t_end:
        if needle in (tmp_path / "two_hosts.log").read_text(errors="replace"):
            return
        assert proc.poll() is None, (tmp_path / "two_hosts.log").read_text(errors="replace")[-3000:]
        time.sleep(0.2)
    raise AssertionError(f"no {needle!r} in {timeout:g} s")


def _short_scenario(tmp_path, duration: float) -> Path:
    data = yaml.safe_load((ROOT / "config" / "scenarios" / "thesis_5_4_3.yaml").read_text())
    data["duration_s"] = duration
    path = tmp_path / "thesis_5_4_3_short.yaml"
    path.write_text(yaml.safe_dump(data, sort_keys=False))
    return path


@needs_ns
def test_lockstep_across_hosts_equals_the_offline_runner(tmp_path):
    scenario = _short_scenario(tmp_path, 1.2)         # past t = 1 s: the nodes' 1 Hz diagnostics
    key_file = tmp_path / "session.key"             # authenticated across the hosts
    key_file.write_bytes(os.urandom(32).hex().encode())
    key_file.chmod(0o600)
    before = _ns_names()
    proc = _launch(tmp_path, "--lockstep", "--scenario", str(scenario), "--duration", "300",
                   "--key-file", str(key_file))
    stranger = None
    try:
        _wait_for(tmp_path, proc, "nodes up", 120.0)
        # a stranger on the relay host (on the path between the sites, reaching both)
        relay_ns = next(n for n in _ns_names() - before if n.endswith("_relay"))
        env = dict(os.environ, ROS_DOMAIN_ID=str(60 + os.getpid() % 40))
        env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
        stranger = subprocess.Popen(
            ["ip", "netns", "exec", relay_ns, "env", *(f"{k}={v}" for k, v in Hosts(tag="x").env("relay").items()),
             sys.executable, str(Path(__file__).parent / "stranger.py"), str(tmp_path / "stranger.json")],
            env=env, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True)
        _wait_for(tmp_path, proc, "steps done", 240.0)
        time.sleep(3.0)                              # the last deliveries into the bags
    finally:
        if stranger is not None:
            stranger.send_signal(signal.SIGINT)
            try:
                stranger.communicate(timeout=30)
            except subprocess.TimeoutExpired:         # a slow end under load: what it sent is on file
                stranger.kill()
                stranger.communicate()
        text = _stop(proc, tmp_path)
    sent = json.loads((tmp_path / "stranger.json").read_text())
    print("stranger:", sent)
    assert sent["torque_cmd"] > 10 and sent["unsigned_packet"] > 5, sent
    assert "hosts removed" in text and _ns_names() == before
    assert "lockstep_timeout_s" not in text, "a step went without its torque"
    rates = [line for line in text.splitlines() if "steps/s" in line]
    print("lockstep across hosts:", rates[-1] if rates else "(no progress line)")
    cfg = load_scenario(scenario)
    off, kept = offline_with_estimates(cfg)
    N = len(off.t)
    msgs = _messages(tmp_path / "bags" / "relay" / "s")
    # the controller's (signed) commands, not the stranger's
    worst = max_differences(msgs, off, kept, commands=lambda m: m.header.frame_id.startswith("hmac-sha256:"))
    print("max |two hosts - offline|:", json.dumps(worst))
    assert all(v == 0.0 for v in worst.values()), {k: v for k, v in worst.items() if v}
    # every packet crossed the hosts signed, every command was its controller's (none refused)
    for s in SIDES:
        assert all(len(m.mac) == 64 for m in msgs[f"/{s}/outbound"]), s
        genuine = [m for m in msgs[f"/{s}/torque_cmd"] if m.header.frame_id.startswith("hmac-sha256:")]
        assert len(genuine) == N, s
    forged = [m for m in msgs["/slave/torque_cmd"] if not m.header.frame_id]
    # the recorder records the stranger too (it may miss the first ones, before they matched)
    assert 0 < len(forged) <= sent["torque_cmd"]
    assert not [m for m in msgs["/master/torque_cmd"] if not m.header.frame_id]
    assert key_file.read_text() not in text            # the secret is never logged
    # the stranger's forgeries were each refused and counted where they landed (the slave host's
    # bag holds the slave nodes' /diagnostics), and the session above stayed the runner's
    slave = _messages(tmp_path / "bags" / "slave" / "s")
    dev = _diag_values(slave, "/slave/device")[-1]
    ctl = _diag_values(slave, "/slave/controller")[-1]
    assert int(dev["commands_unauthenticated"]) > 0, dev
    assert int(ctl["packets_unsigned"]) > 0 and int(ctl["packets_bad_mac"]) > 0, ctl
    if sent["replay"]:
        assert int(ctl["packets_rejected_out_of_order"]) > 0, ctl
    print("refused on the slave host:", {k: dev[k] for k in ("commands_unauthenticated",)},
          {k: ctl[k] for k in ("packets_unsigned", "packets_bad_mac", "packets_rejected_out_of_order")})
    # each host recorded what it sees: the other site's chain stays on its own host
    seen = {h: set(_messages(tmp_path / "bags" / h / "s")) for h in ("master", "slave")}
    assert "/master/estimate" in seen["master"] and "/slave/estimate" not in seen["master"]
    assert "/slave/estimate" in seen["slave"] and "/master/estimate" not in seen["slave"]
    assert "/clock" in seen["master"] and "/clock" in seen["slave"]


def _diag_values(msgs, name: str) -> list[dict]:
    out = []
    for m in msgs.get("/diagnostics", []):
        for st in m.status:
            if st.name == name:
                out.append({kv.key: kv.value for kv in st.values})
    return out


@needs_ns
def test_realtime_across_hosts_survives_a_cut_link(tmp_path):
    """The master's link down for 2 s in the middle of a realtime session (composed sites)."""
    scenario = _short_scenario(tmp_path, 600.0)
    before = _ns_names()
    proc = _launch(tmp_path, "--realtime", "--composed", "--scenario", str(scenario), "--duration", "18")
    cut = {}
    try:
        _wait_for(tmp_path, proc, "nodes up", 120.0)
        time.sleep(5.0)
        tag = next(n for n in _ns_names() - before if n.endswith("_relay"))[: -len("_relay")]
        h = Hosts(tag=tag)
        # each end of the cut is stamped before its `ip` calls begin: the link changes state
        # somewhere inside set_link (four `ip` calls, tens of ms under load), never before it
        cut["down"] = time.time()
        h.set_link("master", "relay", up=False)
        cut["down_done"] = time.time()
        time.sleep(2.0)
        cut["up"] = time.time()
        h.set_link("master", "relay", up=True)
        cut["up_done"] = time.time()
        proc.wait(timeout=120.0)
    finally:
        text = _stop(proc, tmp_path)
    assert "hosts removed" in text and _ns_names() == before
    assert "Traceback" not in text
    print("link cut (wall):", cut)
    for side in SIDES:
        msgs = _messages(tmp_path / "bags" / side / "s")
        # the device stayed within the scenario's range (3.2 rad divergence bound)
        q = np.array([m.position for m in msgs[f"/{side}/truth"]])
        assert len(q) > 100 and np.all(np.isfinite(q)) and np.max(np.abs(q)) < 3.2, side
        ctl = _diag_values(msgs, f"/{side}/controller")
        assert ctl, side
        # the first report that saw the cut's disengagement, and the first that saw the coupling
        # come back after it (the last report may already see the other site stopping at the
        # session's end, a later disengagement of its own)
        lost = next(v for v in ctl if float(v["last_disengaged_at_s"]) > cut["down"])
        lost_at = float(lost["last_disengaged_at_s"])
        back = next((v for v in ctl if float(v["last_engaged_at_s"]) > lost_at), None)
        assert back is not None, (side, "never re-engaged after the cut", ctl[-1])
        back_at = float(back["last_engaged_at_s"])
        print(side, "disengaged at", lost_at - cut["down"], "s after the cut; re-engaged",
              back_at - cut["up"], "s after the link came back")
        assert cut["down"] < lost_at < cut["up"] + 1.0, (side, lost_at, cut)
        assert back_at > cut["up"] and int(lost["disengagements"]) >= 1, (side, back_at, cut)
    relay = _messages(tmp_path / "bags" / "relay" / "s")
    dirs = {m.direction for m in relay["/relay/stats"]}
    assert len(dirs) == 2 and all(m.sent >= m.delivered for m in relay["/relay/stats"])
