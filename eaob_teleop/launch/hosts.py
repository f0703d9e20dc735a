"""Hosts on one machine: network namespaces joined by veth links, and the two-host graph in them.

:class:`Hosts` makes one network namespace per host (``master``, ``relay``, ``slave``: the relay
host in between, so the master and slave hosts share no link and everything between the sites
crosses the relay host, as the delay emulator sits on the network path), joins neighbours by a
veth pair, addresses each link from a private range (10.231.L.1/24 and .2, L = the link's index;
these exist only inside the namespaces), brings the loopbacks up and routes multicast
(224.0.0.0/4) over each link. Nothing else: each namespace has its loopback and its veth ends,
nothing reaches the root namespace or beyond. :meth:`Hosts.remove` deletes the namespaces (the
veth pairs go with them); the context manager always does, also when the body raises.

DDS across the links (:meth:`Hosts.env`): Fast DDS (Jazzy's PyPI wheels) discovers by SPDP
multicast on each interface (ROS_AUTOMATIC_DISCOVERY_RANGE=SUBNET, only for the processes inside
the namespaces; every other process keeps LOCALHOST) and carries the data over UDPv4 only
(FASTDDS_BUILTIN_TRANSPORTS=UDPv4): its default shared-memory transport would let two
namespaces of one machine talk through /dev/shm, around the link, and a cut link would then cut
nothing.

:func:`two_host_processes` is the graph of ``scripts/run_two_hosts.sh``: per host a recorder
(what that host sees: ``/master/recorder``, ``/recorder`` on the relay host, ``/slave/recorder``),
the relay on the relay host, each site on its own host; in lockstep the one phantom_sim that
steps both devices and owns /clock runs on the relay host (the simulated world: the /clock, the
master's hw topics and the step handshake cross a link), in realtime each host simulates its own
device (``phantom_sim`` with ``role`` = the side).

Why: teleoperation exists because operator and robot are in different places; the DESIGN's
promise that the sites talk DDS directly across hosts, with nothing else changed, is tested here
on real (namespaced) IP links instead of the loopback.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
from typing import Iterable

from .graph import (CONFIG_DIR, LaunchError, Proc, _separate, recorder_node, relay_node, side_sim_node,
                    sim_node, site_nodes, site_processes)

__all__ = ["HOSTS", "Hosts", "NamespaceError", "can_make_namespaces", "sweep_stale", "two_host_processes"]

#: the hosts, in the order of the chain of links (master - relay - slave)
HOSTS = ("master", "relay", "slave")
#: the environment of every process inside a namespace: discovery on the links, UDP only
NS_ENV = {"ROS_AUTOMATIC_DISCOVERY_RANGE": "SUBNET", "FASTDDS_BUILTIN_TRANSPORTS": "UDPv4"}
_PREFIX = "eaob"
#: lockstep across hosts: wall time after the graph is seen up before step 0 (one host: 1 s). The
#: simulator sees every node and topic, not whether each pair of the chain (device -> observer ->
#: controller -> device) has matched across the links; that takes longer than on one host
LOCKSTEP_START_DELAY_S = 3.0


class NamespaceError(LaunchError):
    """A namespace or link could not be made (not root, no ``ip``); the message says why."""


def _ip(*args: str, check: bool = True) -> subprocess.CompletedProcess:
    p = subprocess.run(["ip", *args], capture_output=True, text=True)
    if check and p.returncode != 0:
        raise NamespaceError(f"ip {' '.join(args)}: {p.stderr.strip() or f'status {p.returncode}'}")
    return p


def can_make_namespaces() -> tuple[bool, str]:
    """(True, "") if this process can make network namespaces, else (False, why)."""
    if shutil.which("ip") is None:
        return False, "the ip command (iproute2) is not installed"
    if os.geteuid() != 0:
        return False, "network namespaces need root"
    probe = f"{_PREFIX}{os.getpid()}_probe"
    p = _ip("netns", "add", probe, check=False)
    if p.returncode != 0:
        return False, f"ip netns add failed: {p.stderr.strip()}"
    _ip("netns", "del", probe, check=False)
    return True, ""


def sweep_stale() -> list[str]:
    """Delete the namespaces a killed run left (``eaob<PID>_*`` whose PID is gone); their names."""
    p = _ip("netns", "list", check=False)
    gone = []
    for line in p.stdout.splitlines():
        name = line.split()[0] if line.split() else ""
        m = re.fullmatch(rf"{_PREFIX}(\d+)_\w+", name)
        if m and not os.path.exists(f"/proc/{m.group(1)}"):
            _ip("netns", "del", name, check=False)
            gone.append(name)
    return gone


class Hosts:
    """Network namespaces for ``hosts`` joined in a chain of veth links (see the module doc)."""

    def __init__(self, hosts: Iterable[str] = HOSTS, tag: str | None = None) -> None:
        self.hosts = tuple(hosts)
        if len(self.hosts) < 2 or len(set(self.hosts)) != len(self.hosts):
            raise ValueError(f"hosts: at least two distinct names, got {self.hosts}")
        self.tag = tag or f"{_PREFIX}{os.getpid()}"
        #: (host a, host b) per link, in chain order
        self.links = list(zip(self.hosts, self.hosts[1:]))
        self.made: list[str] = []

    # --- names ---------------------------------------------------------------------------
    def ns(self, host: str) -> str:
        """The namespace of ``host``."""
        if host not in self.hosts:
            raise ValueError(f"host {host!r}: one of {', '.join(self.hosts)}")
        return f"{self.tag}_{host}"

    def _link(self, a: str, b: str) -> int:
        for i, pair in enumerate(self.links):
            if set(pair) == {a, b}:
                return i
        raise ValueError(f"no link between {a} and {b}")

    def dev(self, host: str, peer: str) -> str:
        """``host``'s end of the link to ``peer`` (at most 15 characters, as Linux wants)."""
        i = self._link(host, peer)
        return f"v{self.tag[len(_PREFIX):]}{i}{host[0]}"[:15]

    def address(self, host: str, peer: str) -> str:
        """``host``'s address on the link to ``peer`` (10.231.L.1 for the first of the pair)."""
        i = self._link(host, peer)
        return f"10.231.{i}.{1 + self.links[i].index(host)}"

    # --- make and remove -----------------------------------------------------------------
    def create(self) -> "Hosts":
        sweep_stale()
        try:
            for h in self.hosts:
                _ip("netns", "add", self.ns(h))
                self.made.append(self.ns(h))
                _ip("-n", self.ns(h), "link", "set", "lo", "up")
            for i, (a, b) in enumerate(self.links):
                da, db = self.dev(a, b), self.dev(b, a)
                _ip("link", "add", da, "netns", self.ns(a), "type", "veth", "peer", "name", db,
                    "netns", self.ns(b))
                for h, d, peer in ((a, da, b), (b, db, a)):
                    _ip("-n", self.ns(h), "addr", "add", f"{self.address(h, peer)}/24", "dev", d)
                    _ip("-n", self.ns(h), "link", "set", d, "up")
                    _ip("-n", self.ns(h), "route", "add", "224.0.0.0/4", "dev", d, "metric", str(100 + i))
        except BaseException:
            self.remove()
            raise
        return self

    def remove(self) -> None:
        """Delete every namespace made (their veth ends with them); never raises."""
        for ns in reversed(self.made):
            _ip("netns", "del", ns, check=False)
        self.made = []

    def __enter__(self) -> "Hosts":
        return self.create()

    def __exit__(self, *exc) -> None:
        self.remove()

    # --- inside ------------------------------------------------------------------------------
    def env(self, host: str) -> dict[str, str]:
        """The variables a process in ``host`` runs with (on top of the launcher's)."""
        self.ns(host)
        return dict(NS_ENV)

    def prefix(self, host: str) -> list[str]:
        """argv prefix that runs a command inside ``host`` with :meth:`env`."""
        return ["ip", "netns", "exec", self.ns(host), "env", *(f"{k}={v}" for k, v in self.env(host).items())]

    def set_link(self, a: str, b: str, up: bool) -> None:
        """Bring the link between ``a`` and ``b`` down (a cut cable) or up again. A link going
        down takes its routes with it; the kernel restores the link's own prefix route when it
        comes up, not the multicast route added here (DDS discovery), so that one is put back."""
        state = "up" if up else "down"
        metric = str(100 + self._link(a, b))
        for h, peer in ((a, b), (b, a)):
            _ip("-n", self.ns(h), "link", "set", self.dev(h, peer), state)
            if up:
                _ip("-n", self.ns(h), "route", "replace", "224.0.0.0/4", "dev", self.dev(h, peer),
                    "metric", metric)

    def interfaces(self, host: str) -> list[str]:
        """The interface names in ``host`` (lo and its veth ends)."""
        out = _ip("-n", self.ns(host), "-o", "link", "show").stdout
        return [line.split(":")[1].strip().split("@")[0] for line in out.splitlines()]


def two_host_processes(hosts: Hosts, scenario: str, *, mode: str = "realtime", bag_dir="bags",
                       session: str | None = None, record: bool = True, composed: bool = False,
                       config_dir=CONFIG_DIR, key_file: str | None = None) -> list[Proc]:
    """The graph of run_two_hosts.sh in ``hosts`` (see the module doc), in start order: the
    recorders, the relay, the master site, the slave site, the simulation last. ``composed``:
    each site in one ``site`` process (in realtime with its own simulated device, as
    ``run_SIDE.sh --sim --composed``). ``key_file``: every site node signs and checks with it."""
    def inside(host: str, proc: Proc) -> Proc:
        return Proc(f"{host}:{proc.name}", proc.nodes, (*hosts.prefix(host), *proc.argv))

    out: list[Proc] = []
    if record:
        for host in hosts.hosts:
            kind, args = recorder_node(f"{bag_dir}/{host}", session, mode)
            if host != "relay":                # /master/recorder, /slave/recorder: one name each
                args = [*args, "-r", f"__ns:=/{host}"]
            out.append(inside(host, _separate("recorder", (kind, args))))
    out.append(inside("relay", _separate("delay_relay", relay_node(scenario, mode, config_dir))))
    realtime = mode != "lockstep"
    for side in ("master", "slave"):
        if composed:                          # realtime: this host's simulated device in it, last
            out += [inside(side, p) for p in site_processes(side, scenario, mode=mode, composed=True,
                                                             sim=realtime, config_dir=config_dir,
                                                             key_file=key_file)]
        else:
            out += [inside(side, _separate(f"{side}/{k}", (k, a)))
                    for k, a in site_nodes(side, scenario, mode, config_dir, key_file)]
    if not realtime:
        kind, args = sim_node(scenario, mode, record, None, config_dir)
        # discovery across the links takes longer than on the loopback: with the 1 s of one host
        # the master's chain missed step 0 in one run (a lockstep timeout); see LOCKSTEP_START_DELAY_S
        args = [*args, "-p", f"lockstep_start_delay_s:={LOCKSTEP_START_DELAY_S}"]
        out.append(inside("relay", _separate("phantom_sim", (kind, args))))
    elif not composed:
        out += [inside(side, _separate(f"{side}/phantom_sim", side_sim_node(side, scenario, mode, config_dir)))
                for side in ("master", "slave")]
    return out
