"""``eaob-bench graph``: the node graph in realtime at 1/dt for some seconds, in one or more
configurations (:data:`GRAPH_CONFIGS`; eaob_teleop.launch composes them exactly as
scripts/run_all.sh does), measured from outside (DESIGN "Performance", ``graph``): latency,
late periods, recorded messages lost, CPU per process, stability. See :func:`bench_graph_config`
for what each figure is.

Why: the offline runner cannot show what the processes, DDS and the executor cost.
"""

from __future__ import annotations

import os
import shutil
import tempfile
import time
from pathlib import Path

import numpy as np

from .. import native
from ..bag.reader import BagReader
from ..scenario import load_scenario
from ..launch import COMPOSITIONS, Supervisor, child_env, graph_processes

__all__ = ["GRAPH_CONFIGS", "GRAPH_CONFIG_SETS", "LATE_PERIOD_S", "RATE_TARGETS", "SELF_GATED",
           "bench_graph", "bench_graph_config", "bench_graph_rates", "graph_configs", "holds_targets",
           "parse_rates", "scenario_at_rate"]

#: the realtime control period counted late (s); DESIGN "late_periods_fraction"
LATE_PERIOD_S = 1.5e-3
#: the graph configurations ``bench_graph`` measures: one process per node; each site composed
#: (5 processes); every node in one process; two processes pinned to one CPU each
GRAPH_CONFIGS = COMPOSITIONS
#: ``--config`` words that name several configurations (run one after the other, in this order)
GRAPH_CONFIG_SETS = {"both": ("separate", "composed"), "every": GRAPH_CONFIGS}
#: configurations whose phantom_sim shares a process with other nodes: it cannot be started
#: last, so it waits for the graph itself (``realtime_wait_graph``) before its first sample
SELF_GATED = ("all", "split")
SIDES = ("master", "slave")
#: the data topics of each side the recorder must take
DATA_TOPICS = [f"/{s}/{t}" for s in SIDES for t in ("hw/encoder", "truth", "hw/torque", "joint_states",
                                                     "estimate", "torque_cmd", "outbound", "inbound")]
#: how long a node gets to stop on SIGINT before SIGKILL (s)
STOP_TIMEOUT_S = 10.0


def graph_configs(config: str) -> tuple[str, ...]:
    """``--config`` value -> the configurations it names: one of :data:`GRAPH_CONFIGS`, a word
    of :data:`GRAPH_CONFIG_SETS`, or a comma-separated list of them. Raises ValueError."""
    out: list[str] = []
    for word in (w.strip() for w in str(config).split(",")):
        names = GRAPH_CONFIG_SETS.get(word, (word,))
        for c in names:
            if c not in GRAPH_CONFIGS:
                raise ValueError(f"graph config {word!r}: one of {', '.join(GRAPH_CONFIGS)}, "
                                 f"{', '.join(GRAPH_CONFIG_SETS)}, or a comma-separated list")
            if c not in out:
                out.append(c)
    return tuple(out)


def bench_graph(seconds: float = 10.0, scenario: str = "thesis_5_4_3", *, config: str = "both",
                domain_id: int | None = None, keep_dir: str | None = None,
                startup_timeout_s: float = 90.0, log=None) -> dict:
    """:func:`bench_graph_config` for every configuration ``config`` names (:func:`graph_configs`:
    "separate", "composed", "all", "split", "both" = separate then composed, "every" = all four,
    or a comma-separated list), one after the other. Returns the DESIGN ``graph`` keys of the
    last configuration run (the composed one with "both") at the top level, plus every run's full
    figures under its configuration's name: ``{..., "separate": {...}, "composed": {...}}``.
    With ``keep_dir`` each configuration keeps its bag and log in ``keep_dir/CONFIG``."""
    configs = graph_configs(config)
    runs = run_each_config(configs, lambda c: bench_graph_config(
        seconds, scenario, config=c, domain_id=domain_id,
        keep_dir=None if keep_dir is None else os.path.join(keep_dir, c),
        startup_timeout_s=startup_timeout_s, log=log), log)
    return {**runs[configs[-1]], **runs}


def run_each_config(configs, run, log=None) -> dict[str, dict]:
    """``{config: run(config)}`` for each configuration, one after the other, with a pause
    between two (the previous graph's participants leave discovery)."""
    runs: dict[str, dict] = {}
    for i, c in enumerate(configs):
        if i:
            time.sleep(2.0)
        if log:
            log(f"configuration {c}")
        runs[c] = run(c)
    return runs


#: what a configuration must hold at a rate (the realtime issue's composed targets, per period):
#: realtime factor, sensor-to-torque p99 per side (in control periods), late periods (> 1.5
#: periods) as a fraction, recorded messages lost, and the plants bounded
RATE_TARGETS = {"realtime_factor_min": 0.99, "latency_p99_periods_max": 1.0,
                "late_periods_fraction_max": 0.01, "recorded_lost_max": 0}


def parse_rates(text: str) -> tuple[float, ...]:
    """``"250,500,1000"`` -> (250.0, 500.0, 1000.0), ascending. Raises ValueError on anything
    that is not a comma-separated list of finite rates > 0 (Hz)."""
    out = []
    for word in str(text).split(","):
        try:
            r = float(word)
        except ValueError:
            raise ValueError(f"rate {word.strip()!r}: expected a number (Hz)") from None
        if not np.isfinite(r) or r <= 0:
            raise ValueError(f"rate {word.strip()!r}: expected a finite rate > 0 (Hz)")
        out.append(r)
    return tuple(sorted(set(out)))


def scenario_at_rate(scenario: str, rate_hz: float, out_dir: Path) -> str:
    """``scenario`` resolved with ``dt = 1 / rate_hz``, written to ``out_dir`` (every node loads
    this file, so the whole graph runs at that rate); its path."""
    cfg = load_scenario(scenario, overrides=[f"dt={1.0 / rate_hz!r}"])
    path = Path(out_dir) / f"{cfg.name}_at_{rate_hz:g}hz.yaml"
    path.write_text(cfg.to_yaml(), encoding="utf-8")
    return str(path)


def holds_targets(run: dict, rate_hz: float) -> tuple[bool, list[str]]:
    """Whether one graph run at ``rate_hz`` holds :data:`RATE_TARGETS`, and the misses in words."""
    t = RATE_TARGETS
    period_us = 1e6 / rate_hz
    miss = []
    rtf = run.get("realtime_factor", float("nan"))
    if not rtf >= t["realtime_factor_min"]:
        miss.append(f"realtime factor {rtf:.3f} < {t['realtime_factor_min']}")
    for side in SIDES:
        p99 = run["latency_us"][side]["p99"]
        if not p99 <= t["latency_p99_periods_max"] * period_us:
            miss.append(f"{side} latency p99 {p99:.0f} us > {t['latency_p99_periods_max'] * period_us:.0f} us")
    late = run.get("late_periods_fraction", float("nan"))
    if not late < t["late_periods_fraction_max"]:
        miss.append(f"late periods {100 * late:.1f} % >= {100 * t['late_periods_fraction_max']:g} %")
    if run["recorded_lost"] > t["recorded_lost_max"]:
        miss.append(f"{run['recorded_lost']} recorded messages lost")
    if not run["stable"]:
        miss.append("not stable")
    return not miss, miss


def bench_graph_rates(seconds: float, scenario: str, rates, *, config: str = "composed",
                      domain_id: int | None = None, keep_dir: str | None = None, log=None) -> dict:
    """:func:`bench_graph_config` of every configuration ``config`` names at every rate of
    ``rates`` (Hz; the scenario with ``dt = 1/rate``), ascending; per configuration the highest
    rate that holds :data:`RATE_TARGETS` (None: not even the lowest), so a user knows what this
    machine sustains. ``{"rates", "targets", "by_config": {CONFIG: {"highest_rate_held", "runs":
    {RATE: {"holds", "misses", **figures}}}}}``."""
    rates = parse_rates(",".join(str(r) for r in rates))
    out: dict = {"scenario": scenario, "seconds": seconds, "rates": list(rates),
                 "targets": dict(RATE_TARGETS), "native": native.status(), "by_config": {}}
    with tempfile.TemporaryDirectory(prefix="eaob_rates_") as tmp:
        first = True
        for c in graph_configs(config):
            runs: dict[str, dict] = {}
            for rate in rates:
                if not first:
                    time.sleep(2.0)     # the previous graph's participants leave discovery
                first = False
                if log:
                    log(f"configuration {c} at {rate:g} Hz")
                path = scenario_at_rate(scenario, rate, Path(tmp))
                keep = None if keep_dir is None else os.path.join(keep_dir, f"{c}_{rate:g}hz")
                r = bench_graph_config(seconds, path, config=c, domain_id=domain_id, keep_dir=keep, log=log)
                ok, misses = holds_targets(r, rate)
                runs[f"{rate:g}"] = {"rate_hz": rate, "holds": ok, "misses": misses, **r}
            held = [v["rate_hz"] for v in runs.values() if v["holds"]]
            out["by_config"][c] = {"highest_rate_held": max(held) if held else None, "runs": runs}
    return out


def bench_graph_config(seconds: float = 10.0, scenario: str = "thesis_5_4_3", *, config: str = "separate",
                       domain_id: int | None = None, keep_dir: str | None = None,
                       startup_timeout_s: float = 90.0, log=None) -> dict:
    """The node suite in realtime at 1/dt for ``seconds`` in one configuration, as
    scripts/run_all.sh --realtime starts it (both sites, the relay, the recorder, one phantom_sim
    for both devices): "separate", one process per node, "composed" (``--composed``), each
    site's device, observer and controller in one ``site`` process on one EventsExecutor, "all"
    (``--composed all``): every node in one ``site`` process, or "split" (``--composed split``):
    phantom_sim and both sites in one process pinned to CPU 0, recorder and relay in one pinned
    to CPU 1; measured from outside (DESIGN "Performance", ``graph``).

    - ``latency_us.SIDE``: sensor-to-torque latency as phantom_sim measures it: ``hw/torque``
      receive time in its ``_on_torque`` (system clock) minus the torque's ``header.stamp``, which
      the device copies from the encoder sample it answers (phantom_sim stamps ``hw/encoder`` with
      the system time of its publish); 5 us histogram bins, from its last /diagnostics
      (``latency_max_us``, ``latency_n``). ``latency_probe_us``: the same difference at a probe
      node in this process (EventsExecutor), a subscriber of ``hw/torque`` in another process than
      the device, i.e. one inter-process hop (the simulator's own hop in "separate" and
      "composed"; one hop more than the simulator's in "all" and "split").
    - ``late_periods_fraction``: phantom_sim's ``realtime_overruns / steps`` (its tick-to-tick
      wall-clock interval > 1.5 ms), from its /diagnostics once it has finished.
    - ``recorded_lost``: sum over the data topics of (messages the publisher sent, from its
      /diagnostics counters) - (messages in the bag). Counted topics and counters in
      ``recorded_lost_by_topic`` / ``sent``; ``hw/torque`` is counted against what the probe
      or phantom_sim received, the larger (a lower bound of what the device sent; the device has
      no send counter).
    - ``cpu_percent.PROCESS``: (utime + stime) of each process over the run (first torque to last
      torque) per wall second, % of one core; a composed site is one process, ``SIDE/site``; "all"
      is ``all``, "split" ``sim+sites`` and ``recorder+relay``. ``cpu_us_per_period``: the same
      per simulated period; ``realtime_factor``: simulated / wall time.

    In "all" and "split" phantom_sim shares a process and waits for the graph itself
    (``realtime_wait_graph``: the recorder subscribed to its topics) before its first sample.
    Otherwise the graph starts with the simulator last and only once the recorder is subscribed
    to every topic (``truth`` has no other subscriber: the probe holds a placeholder subscription
    until the recorder has its own), so no sample is published before the recorder could take it.
    """
    say = log or (lambda *a: None)
    cfg = load_scenario(scenario)
    if cfg.data.get("type") != "bilateral":
        raise ValueError(f"graph bench: {scenario} is not a bilateral scenario")
    max_steps = int(round(seconds / cfg.dt))
    work, session = _work_dir(keep_dir), "graph"
    domain = int(os.environ.get("ROS_DOMAIN_ID", 0)) if domain_id is None else domain_id
    procs = graph_processes(config, scenario, bag_dir=str(work), session=session, max_steps=max_steps)
    failed = True
    try:
        with open(work / "graph.log", "w", encoding="utf-8") as logf:
            sup = Supervisor("graph", env={**child_env(), "ROS_DOMAIN_ID": str(domain)},
                             stop_timeout_s=STOP_TIMEOUT_S, output=logf, log=say, log_argv=False)
            probe = _Probe(domain, self_gated=config in SELF_GATED)
            try:
                _start_graph(sup, probe, procs, config in SELF_GATED, seconds, startup_timeout_s, say)
                samples = _run_until_torque_stops(probe, {n: p.pid for n, p in sup.started}, seconds,
                                                  startup_timeout_s)
                _drain_diagnostics(probe)
            finally:
                sup.stop_all()
                probe.close()
        out = {"config": config, "scenario": scenario, "seconds": seconds, "dt": cfg.dt,
               "native": native.status(),
               **_figures(probe, samples, {n: p.pid for n, p in sup.started}, work / session, cfg.dt, max_steps),
               "exit_codes": {name: p.returncode for name, p in sup.started},
               "bag": str(work / session) if keep_dir else None,
               "log": str(work / "graph.log") if keep_dir else None, "cpus": os.cpu_count()}
        failed = False
        return out
    finally:
        if failed:
            say(f"{config}: failed; the nodes' log and the bag are in {work}")
        elif not keep_dir:                   # the figures are read: the temporary folder goes
            shutil.rmtree(work, ignore_errors=True)


def _work_dir(keep_dir: str | None) -> Path:
    """``keep_dir`` (created; its previous session removed) or a new temporary directory."""
    work = Path(keep_dir) if keep_dir else Path(tempfile.mkdtemp(prefix="eaob_graph_"))
    work.mkdir(parents=True, exist_ok=True)
    if (work / "graph").exists():
        shutil.rmtree(work / "graph")
    return work


class _Probe:
    """A node in this process on the graph's domain (EventsExecutor): every ``hw/torque`` receive
    time minus its stamp, the last /diagnostics of every node, graph and subscription queries."""

    def __init__(self, domain: int, self_gated: bool) -> None:
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from sensor_msgs.msg import JointState

        from ..nodes.runtime import make_executor

        self._rclpy = rclpy
        self.ctx = _init_context(rclpy, domain)
        self.node = rclpy.create_node("_graph_bench_probe", context=self.ctx)
        self.ex = make_executor("events", context=self.ctx)
        self.ex.add_node(self.node)
        self.lat: dict[str, list[int]] = {s: [] for s in SIDES}
        self.last_torque = 0.0
        self.diags: dict[str, dict[str, str]] = {}
        rel = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        for s in SIDES:
            self.node.create_subscription(JointState, f"/{s}/hw/torque", lambda m, s=s: self._on_torque(s, m), rel)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, rel)
        # (not with a self-gated simulator: it counts truth subscribers to know the recorder is in)
        self.placeholders = [] if self_gated else [
            self.node.create_subscription(JointState, f"/{s}/truth", lambda m: None, 10) for s in SIDES]

    def _on_torque(self, side, msg) -> None:
        now = time.time_ns()
        self.lat[side].append(now - (msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec))
        self.last_torque = time.monotonic()

    def _on_diag(self, msg) -> None:
        for s in msg.status:
            self.diags[s.name] = {kv.key: kv.value for kv in s.values}

    def spin_for(self, t_s: float, until=None) -> bool:
        t_end = time.monotonic() + t_s
        while time.monotonic() < t_end:
            self.ex.spin_once(timeout_sec=0.01)
            if until is not None and until():
                return True
        return False

    def graph_nodes(self) -> set[str]:
        return {(ns.rstrip("/") + "/" + n) for n, ns in self.node.get_node_names_and_namespaces()}

    def recorder_has(self, topics) -> bool:
        return all(any(i.node_name == "recorder" for i in self.node.get_subscriptions_info_by_topic(t))
                   for t in topics)

    def drop_placeholders(self) -> None:
        for p in self.placeholders:
            self.node.destroy_subscription(p)
        self.placeholders = []

    def close(self) -> None:
        self.ex.shutdown()
        self.node.destroy_node()
        self._rclpy.try_shutdown(context=self.ctx)


def _init_context(rclpy, domain: int):
    """A private rclpy Context on ROS domain ``domain`` (rclpy reads ROS_DOMAIN_ID at init)."""
    prev = os.environ.get("ROS_DOMAIN_ID")
    os.environ["ROS_DOMAIN_ID"] = str(domain)
    ctx = rclpy.Context()
    try:
        rclpy.init(args=[], context=ctx)
    finally:
        if prev is None:
            os.environ.pop("ROS_DOMAIN_ID", None)
        else:
            os.environ["ROS_DOMAIN_ID"] = prev
    return ctx


def _wait_graph_up(probe: _Probe, procs, timeout_s: float) -> float:
    """Until every node of ``procs`` is in the graph; the time it took. Raises RuntimeError."""
    want = {fq for p in procs for fq in p.nodes}
    t0 = time.monotonic()
    if not probe.spin_for(timeout_s, lambda: want <= probe.graph_nodes()):
        raise RuntimeError(f"graph did not come up: missing {sorted(want - probe.graph_nodes())}")
    return time.monotonic() - t0


def _start_graph(sup: Supervisor, probe: _Probe, procs, self_gated: bool, seconds: float,
                 startup_timeout_s: float, say) -> None:
    """Self-gated: every process at once (phantom_sim waits for the graph itself). Otherwise every
    process but the simulator, then, once the recorder listens on every other data topic, the
    simulator (it waits for the recorder on its own topics itself)."""
    if self_gated:
        for p in procs:
            sup.start(p)
        t_up = _wait_graph_up(probe, procs, startup_timeout_s)
        say(f"graph up in {t_up:.1f} s; phantom_sim starts itself for {seconds:g} s")
        return
    for p in procs[:-1]:
        sup.start(p)
    t0 = time.monotonic()
    _wait_graph_up(probe, procs[:-1], startup_timeout_s)
    # every data topic but the simulator's has its publisher now, and the recorder subscribes to
    # a topic once it has one (its QoS is the publishers')
    others = [t for t in DATA_TOPICS if not t.endswith(("/hw/encoder", "/truth"))]
    if not probe.spin_for(30.0, lambda: probe.recorder_has(others)):
        raise RuntimeError(f"recorder did not subscribe to {[t for t in others if not probe.recorder_has([t])]}")
    probe.drop_placeholders()
    probe.spin_for(0.5)
    say(f"graph up in {time.monotonic() - t0:.1f} s; starting phantom_sim for {seconds:g} s")
    sup.start(procs[-1])


def _proc_ticks(pid: int) -> int | None:
    """utime + stime of ``pid`` in clock ticks (/proc/<pid>/stat), None once it is gone."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return int(fields[11]) + int(fields[12])        # fields 14 and 15 of stat(5)


def _run_until_torque_stops(probe: _Probe, pids: dict[str, int], seconds: float,
                            startup_timeout_s: float) -> list[tuple[float, dict]]:
    """From the first ``hw/torque`` until none came for 0.5 s (phantom_sim has published its
    max_steps samples): (time, {pid: CPU ticks}) at the first torque and at every 0.1 s with new
    torques."""
    if not probe.spin_for(startup_timeout_s, lambda: probe.last_torque > 0):
        raise RuntimeError("no hw/torque from the graph after phantom_sim started")
    sample = lambda: (time.monotonic(), {pid: _proc_ticks(pid) for pid in pids.values()})  # noqa: E731
    samples = [sample()]
    seen = probe.last_torque
    t_end = time.monotonic() + seconds * 3 + 30
    while time.monotonic() < t_end:
        probe.spin_for(0.1)
        if probe.last_torque != seen:
            seen = probe.last_torque
            samples.append(sample())
        elif time.monotonic() - probe.last_torque > 0.5:
            break
    return samples


def _drain_diagnostics(probe: _Probe) -> None:
    """The last 1 Hz diagnostics of every node, after the graph has drained."""
    probe.spin_for(5.0, lambda: probe.diags.get("/phantom_sim", {}).get("finished") == "True")
    probe.spin_for(2.5)


def _pctl(v, q: float) -> float:
    return float(np.percentile(v, q)) if len(v) else float("nan")


def _cpu_percent(samples, pids: dict[str, int]) -> tuple[dict[str, float], float]:
    """% of one core per process between the first and the last sample; the window (s)."""
    hz = os.sysconf("SC_CLK_TCK")
    (ta, ca), (tb, cb) = samples[0], samples[-1]
    wall = max(tb - ta, 1e-9)
    cpu = {}
    for name, pid in pids.items():
        ok = ca.get(pid) is not None and cb.get(pid) is not None
        cpu[name] = 100.0 * (cb[pid] - ca[pid]) / hz / wall if ok else float("nan")
    return cpu, wall


def _latencies(probe: _Probe) -> tuple[dict, dict]:
    """(the probe's latency per side, phantom_sim's own: what reaches the plant; the probe's
    where the simulator reports none), us: {"p50", "p99", "max", "n"}."""
    probe_lat = {}
    for s in SIDES:
        v = np.asarray(probe.lat[s], dtype=float) * 1e-3
        probe_lat[s] = {"p50": _pctl(v, 50), "p99": _pctl(v, 99),
                        "max": float(v.max()) if len(v) else float("nan"), "n": int(len(v))}
    sim = probe.diags.get("/phantom_sim", {})
    sim_lat = {}
    for s in SIDES:
        try:
            sim_lat[s] = {k: float(sim[f"torque_latency_{k}_us_{s}"]) for k in ("p50", "p99", "max")}
            sim_lat[s]["n"] = int(sim[f"torque_latency_n_{s}"])
        except (KeyError, ValueError):
            sim_lat[s] = dict(probe_lat[s])
    return probe_lat, sim_lat


def _sent(diags: dict, steps: int, probe_lat: dict, sim_lat: dict) -> dict[str, int]:
    """Messages sent per data topic, from the publishers' /diagnostics counters; ``hw/torque``:
    what the probe or the simulator received, the larger (a lower bound of what was sent)."""
    sent: dict[str, int] = {}
    for s in SIDES:
        sent[f"/{s}/hw/encoder"] = sent[f"/{s}/truth"] = steps
        c = diags.get(f"/{s}/controller", {})
        if "torques" in c:
            sent[f"/{s}/torque_cmd"] = int(c["torques"])
        if "packets_sent" in c:
            sent[f"/{s}/outbound"] = int(c["packets_sent"])
        sent[f"/{s}/hw/torque"] = max(probe_lat[s]["n"], sim_lat[s]["n"])
    r = diags.get("/delay_relay", {})
    for direction, dst in (("master_to_slave", "slave"), ("slave_to_master", "master")):
        if f"{direction}_delivered" in r:
            sent[f"/{dst}/inbound"] = int(r[f"{direction}_delivered"])
    return sent


def _recorded(bag_path: Path, sent: dict[str, int]) -> tuple[dict, dict, dict]:
    """(messages per topic in the bag, lost per counted topic, max |q| of each side's truth)."""
    counts = dict(BagReader(bag_path).counts)
    lost = {t: max(0, n - int(counts.get(t, 0))) for t, n in sorted(sent.items())}
    q_max = {}
    for s in SIDES:
        qs = [max(abs(x) for x in m.msg.position) for m in BagReader(bag_path).decoded_messages(f"/{s}/truth")]
        q_max[s] = float(max(qs)) if qs else float("nan")
    return counts, lost, q_max


def _figures(probe: _Probe, samples, pids: dict[str, int], bag_path: Path, dt: float, max_steps: int) -> dict:
    """The DESIGN ``graph`` figures of one run (see :func:`bench_graph_config`)."""
    cpu, wall = _cpu_percent(samples, pids)
    probe_lat, sim_lat = _latencies(probe)
    sim = probe.diags.get("/phantom_sim", {})
    steps, overruns, diverged = (int(sim.get(k, 0)) for k in ("steps", "realtime_overruns", "diverged"))
    sent = _sent(probe.diags, steps, probe_lat, sim_lat)
    counts, lost, q_max = _recorded(bag_path, sent)
    per = lambda v: v if steps else float("nan")  # noqa: E731
    return {
        "latency_us": {s: {"p50": sim_lat[s]["p50"], "p99": sim_lat[s]["p99"]} for s in SIDES},
        "latency_max_us": {s: sim_lat[s]["max"] for s in SIDES},
        "latency_n": {s: sim_lat[s]["n"] for s in SIDES},
        "latency_probe_us": probe_lat,
        "late_periods_fraction": per(overruns / steps if steps else 0.0),
        "late_periods": overruns,
        "periods": steps,
        "recorded_lost": int(sum(lost.values())),
        "recorded_lost_by_topic": lost,
        "sent": sent,
        "recorded": {t: int(counts.get(t, 0)) for t in sorted(counts)},
        "cpu_percent": cpu,
        "cpu_window_s": wall,
        # CPU per simulated period (what a core must give per dt to hold realtime), and how fast
        # the simulation actually ran against the wall clock (1.0 = realtime)
        "cpu_us_per_period": {k: per(v * wall * 1e4 / steps if steps else 0.0) for k, v in cpu.items()},
        "realtime_factor": per(steps * dt / wall),
        "q_abs_max": q_max,
        # phantom_sim's count of plants it stopped as diverged (it then ends the run early)
        "diverged": diverged,
        # the realtime loop's plant stayed bounded (|q| < 10 rad on both sides) for every period
        "stable": bool(all(np.isfinite(v) and v < 10.0 for v in q_max.values())
                       and diverged == 0 and steps == max_steps),
    }
