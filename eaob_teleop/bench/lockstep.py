"""``eaob-bench lockstep``: the lockstep graph's speed, in one or more configurations, measured
from outside, and (``check_equal``) whether what it recorded is the offline runner's, bit for bit.

Contract. :func:`bench_lockstep_config` starts the graph of ``scripts/run_all.sh SCENARIO
--lockstep [--composed sites|all|split]`` (the process list of
:func:`eaob_teleop.launch.graph_processes` in lockstep mode, every process started in order by a
:class:`eaob_teleop.launch.Supervisor`; phantom_sim waits for the graph and the recorder itself,
as in run_all.sh) plus phantom_sim's ``max_steps`` = ``steps``, records into a bag (a temporary
directory, removed afterwards, or ``keep_dir``), waits until phantom_sim has done its steps (or
the steps stall), stops every process (SIGINT, SIGKILL after 10 s) and returns its figures. No
figure is judged here: the speed is reported, never asserted; only ``lockstep_timeouts`` and
``relay_tick_timeouts`` must be 0 on a healthy run, and ``bit_identical`` true with
``check_equal``. The measuring node (a probe in this process, EventsExecutor, on the graph's
domain) subscribes to ``/clock`` and ``/diagnostics`` only: one more ``/clock`` reader than
run_all.sh has.

What each figure is:

- ``steps``: phantom_sim's ``steps`` counter from its last /diagnostics (samples published;
  == ``steps_wanted`` on a complete run); ``finished``: phantom_sim says it is done.
- ``wall_s``: wall time (this process's monotonic clock) from the receipt of the first
  ``/clock`` (step 0) to the receipt of the last one (step ``steps`` - 1) at the probe;
  ``steps_per_s`` = (last k - first k) / ``wall_s``; ``realtime_factor`` = the simulated time
  over that span / ``wall_s`` (= ``steps_per_s`` * dt). ``sim_progress_steps_per_s``: the rate of
  phantom_sim's own last progress line ("lockstep: K of N steps (R steps/s, ...)", every 5 s),
  None on a run shorter than that. ``startup_s``: from the first process started to step 0.
- ``cpu_percent.PROCESS``: (utime + stime) of each process (/proc/PID/stat, as ``eaob-bench
  graph``) over the stepping window (first /clock to the last 0.1 s sample with new steps) per
  wall second, % of one core; ``cpu_us_per_step.PROCESS``: the same CPU time per step of that
  window (``cpu_us_per_step_sum``: summed over the processes: the graph's CPU cost of one step).
  Processes by start name: one per node ("separate"), ``SIDE/site`` ("composed"), ``all``.
- ``lockstep_timeouts`` (per side in ``lockstep_timeouts_by_side``): phantom_sim's counters of
  steps whose torque did not come within ``lockstep_timeout_s``; ``relay_tick_timeouts``: the
  relay ticks waited for in vain, summed over phantom_sim's counter and, where a controller
  waits for the tick itself and reports one, the controllers' (``relay_tick_timeouts_by_node``),
  from their last /diagnostics; ``sim_counts``: all phantom_sim's counters (late / early /
  duplicate / rejected torques, diverged).
- ``recorded``: messages per topic in the bag; ``recorded_missing``: per per-step topic
  (/clock, each side's hw/encoder, truth, joint_states, estimate, torque_cmd, hw/torque,
  outbound) ``steps`` - its count, where positive.
- ``loadavg_1min_start`` / ``_end``: os.getloadavg()[0] before the graph starts and after it
  stopped; ``cpu_model``, ``cpus`` (os.cpu_count()), ``usable_cpus`` (this process's affinity);
  ``native``: which compiled paths this process loads (:func:`eaob_teleop.native.status`; the
  nodes load the same); ``commit``: ``git rev-parse --short HEAD`` of the source tree, if any.
- ``check_equal`` (:func:`compare_with_offline`): the bag against
  :func:`eaob_teleop.run.bilateral.run_bilateral` on the same scenario shortened to the same
  number of samples (``duration_s`` = (steps - 1) dt), turned into the messages the lockstep
  graph records by :func:`eaob_teleop.run.bag.run_topics`: ``equal_max_abs_diff.TOPIC`` (max
  over the compared fields of max |graph - offline|; both NaN counts as equal, one NaN or a
  count / shape mismatch as inf) for /SIDE/hw/torque (effort), torque_cmd (effort), estimate
  (every Estimate field), truth (position, velocity, effort), hw/encoder (position);
  ``equal_by_field`` per field, ``equal_stamps`` (the stamps equal t_k = k dt), ``equal_samples``
  ([graph, offline] counts); ``bit_identical``: every difference 0.0, every stamp and count equal.

:func:`bench_lockstep` runs several configurations one after the other (2 s apart, for the
previous graph's participants to leave discovery) and computes the offline reference once.

Why: the lockstep graph's speed (target >= 300 steps/s with separate processes) was read by hand
from phantom_sim's progress lines; a figure must be something a command reproduces.
"""

from __future__ import annotations

import os
import re
import shutil
import subprocess
import tempfile
import time
from pathlib import Path

import numpy as np

from .. import native
from ..bag.reader import BagReader
from ..bag.schema import ESTIMATE_FIELDS
from ..launch import Supervisor, child_env, graph_processes
from ..launch.graph import usable_cpus
from ..scenario import load_scenario
from .graph import (STOP_TIMEOUT_S, _cpu_percent, _drain_diagnostics, _init_context, _proc_ticks, _Probe,
                    _wait_graph_up, _work_dir, graph_configs, run_each_config)

__all__ = ["LOCKSTEP_TARGET_STEPS_PER_S", "EQUAL_TOPICS", "bench_lockstep", "bench_lockstep_config",
           "compare_with_offline", "offline_reference"]

#: the issue's target for "separate" (reported beside the figure, never asserted)
LOCKSTEP_TARGET_STEPS_PER_S = 300.0
SIDES = ("master", "slave")
SESSION = "lockstep"
#: topic below /SIDE/ -> (load_session slot, the compared fields)
EQUAL_TOPICS = {"hw/torque": ("torque", ("effort",)), "torque_cmd": ("torque_cmd", ("effort",)),
                "estimate": ("estimate", tuple(ESTIMATE_FIELDS)),
                "truth": ("truth", ("position", "velocity", "effort")),
                "hw/encoder": ("encoder", ("position",))}
#: topics with one message per step
PER_STEP = ["/clock", *(f"/{s}/{t}" for s in SIDES for t in ("hw/encoder", "truth", "joint_states", "estimate",
                                                            "torque_cmd", "hw/torque", "outbound"))]
#: phantom_sim's progress line (nodes/phantom_sim.progress_line)
_PROGRESS = re.compile(r"lockstep: (\d+) of (\d+) steps \((\d+) steps/s")
ROOT = Path(__file__).resolve().parents[2]


PROBE_NODE = "_lockstep_bench_probe"


def _probe_sees_step_0(procs: list) -> list:
    """The graph's processes with phantom_sim (the last node of the last process, as
    graph_processes orders them) holding step 0 until the probe subscribes to /clock: the
    simulator waits only for the /clock readers it has discovered, and a probe discovered late
    would miss the first steps."""
    last = procs[-1]
    if not last.nodes or last.nodes[-1] != "/phantom_sim":
        raise ValueError(f"graph processes: phantom_sim is not the last node ({last.nodes})")
    return [*procs[:-1], last._replace(argv=(*last.argv, "-p", f"lockstep_wait_clock_readers:=[{PROBE_NODE}]"))]


class _ClockProbe(_Probe):
    """graph.py's probe (its graph queries, spin and close), subscribed to ``/clock`` (the wall
    receipt time of the first and the last step) and ``/diagnostics`` only."""

    def __init__(self, domain: int, dt_ns: int) -> None:   # noqa: D107 - not _Probe's subscriptions
        import rclpy
        from diagnostic_msgs.msg import DiagnosticArray
        from rclpy.qos import QoSProfile, ReliabilityPolicy
        from rosgraph_msgs.msg import Clock

        from ..nodes.runtime import make_executor

        self._rclpy = rclpy
        self.ctx = _init_context(rclpy, domain)
        self.node = rclpy.create_node(PROBE_NODE, context=self.ctx)
        self.ex = make_executor("events", context=self.ctx)
        self.ex.add_node(self.node)
        self.diags: dict[str, dict[str, str]] = {}
        self.placeholders: list = []
        self.dt_ns = dt_ns
        self.first: tuple[float, int] | None = None      # (monotonic s, k)
        self.last: tuple[float, int] | None = None
        self.clocks = 0
        rel = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
        self.node.create_subscription(Clock, "/clock", self._on_clock, rel)
        self.node.create_subscription(DiagnosticArray, "/diagnostics", self._on_diag, rel)

    def _on_clock(self, msg) -> None:
        now = time.monotonic()
        k = (msg.clock.sec * 1_000_000_000 + msg.clock.nanosec) // self.dt_ns
        if self.first is None:
            self.first = (now, k)
        self.last = (now, k)
        self.clocks += 1

    @property
    def sim(self) -> dict[str, str]:
        return self.diags.get("/phantom_sim", {})


def _cpu_model() -> str:
    try:
        with open("/proc/cpuinfo", encoding="utf-8", errors="replace") as fh:
            for line in fh:
                if line.lower().startswith(("model name", "hardware", "processor\t: arm")):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    import platform

    return platform.processor() or platform.machine()


def _commit() -> str | None:
    try:
        out = subprocess.run(["git", "-C", str(ROOT), "rev-parse", "--short", "HEAD"], capture_output=True,
                             text=True, timeout=10)
    except (OSError, subprocess.SubprocessError):
        return None
    if out.returncode != 0:
        return None
    return out.stdout.strip() or None


def offline_reference(scenario: str, steps: int):
    """``(result, topics, wall_s)``: run_bilateral on ``scenario`` shortened to ``steps`` samples
    (``duration_s`` = (steps - 1) dt; the first samples do not depend on the duration) and the
    messages the lockstep graph records of it (:func:`eaob_teleop.run.bag.run_topics`)."""
    from ..run.bag import run_topics
    from ..run.bilateral import run_bilateral

    dt = load_scenario(scenario).dt
    cfg = load_scenario(scenario, overrides=[f"duration_s={(steps - 1) * dt!r}"])
    t0 = time.monotonic()
    result = run_bilateral(cfg, progress=False)
    return result, run_topics(result), time.monotonic() - t0


def _max_abs_diff(a: np.ndarray, b: np.ndarray) -> float:
    """max |a - b|; NaN at the same place in both is equal, NaN in one only is inf; shapes that
    differ are inf; no element: 0.0."""
    if a.shape != b.shape:
        return float("inf")
    if a.size == 0:
        return 0.0
    na, nb = np.isnan(a), np.isnan(b)
    if np.any(na != nb):
        return float("inf")
    d = np.abs(np.where(na, 0.0, a) - np.where(nb, 0.0, b))
    return float(d.max())


def compare_with_offline(bag_path, topics: dict, dt: float) -> dict:
    """The recorded session at ``bag_path`` against the offline runner's messages ``topics``
    (:func:`offline_reference`); see the module docstring (``check_equal``)."""
    from ..replay.session import load_session

    slots = sorted({slot for slot, _ in EQUAL_TOPICS.values()})
    session = load_session(bag_path, slots=slots, relay=False)
    dt_ns = int(round(dt * 1e9))
    by_field: dict[str, dict[str, float]] = {}
    stamps_ok: dict[str, bool] = {}
    samples: dict[str, list[int]] = {}
    for s in SIDES:
        for sub, (slot, fields) in EQUAL_TOPICS.items():
            topic = f"/{s}/{sub}"
            ref = [d for _, d in topics[topic][1]]
            got = getattr(session.sides[s], slot)
            n_got = 0 if got is None else int(got["stamp_ns"].size)
            samples[topic] = [n_got, len(ref)]
            want_stamps = np.arange(len(ref), dtype=np.int64) * dt_ns
            stamps_ok[topic] = got is not None and np.array_equal(got["stamp_ns"], want_stamps)
            by_field[topic] = {}
            for f in fields:
                b = np.asarray([d[f] for d in ref], dtype=float)
                b = b.reshape(len(ref), -1) if b.ndim != 1 else b
                if got is None:
                    by_field[topic][f] = float("inf")
                    continue
                a = np.asarray(got[f], dtype=float)
                a = a.reshape(n_got, -1) if a.ndim != 1 else a
                if a.ndim == 2 and b.ndim == 2 and a.shape[1] == 0 == b.shape[1]:
                    a, b = a.reshape(n_got, 0), b.reshape(len(ref), 0)
                by_field[topic][f] = _max_abs_diff(a, b)
    worst = {t: max(v.values()) if v else 0.0 for t, v in by_field.items()}
    identical = (all(v == 0.0 for v in worst.values()) and all(stamps_ok.values())
                 and all(g == r for g, r in samples.values()))
    return {"equal_max_abs_diff": worst, "equal_by_field": by_field, "equal_stamps": stamps_ok,
            "equal_samples": samples, "bit_identical": bool(identical), "equal_notes": list(session.notes)}


def _progress_rate(log_path: Path) -> float | None:
    """The rate of phantom_sim's last progress line in the graph's log, None if there is none."""
    try:
        text = log_path.read_text(encoding="utf-8", errors="replace")
    except OSError:
        return None
    hits = _PROGRESS.findall(text)
    return float(hits[-1][2]) if hits else None


def _run_steps(probe: _ClockProbe, sup: Supervisor, steps: int, startup_timeout_s: float,
               stall_s: float) -> list[tuple[float, dict, int]]:
    """From step 0 until phantom_sim has published ``steps`` samples (its last /clock), finished,
    or no new step for ``stall_s`` (or a process died): (time, {pid: CPU ticks}, last k) at step
    0 and at every 0.1 s with new steps. Raises RuntimeError if step 0 does not come."""
    pids = [p.pid for _, p in sup.started]
    died = lambda: any(p.poll() is not None for _, p in sup.started)  # noqa: E731
    if not probe.spin_for(startup_timeout_s, lambda: probe.first is not None or died()) or probe.first is None:
        dead = [n for n, p in sup.started if p.poll() is not None]
        raise RuntimeError("no /clock from phantom_sim after the graph came up"
                           + (f" (exited: {', '.join(dead)})" if dead else ""))
    sample = lambda: (time.monotonic(), {pid: _proc_ticks(pid) for pid in pids}, probe.last[1])  # noqa: E731
    samples = [sample()]
    seen = probe.last
    while True:
        probe.spin_for(0.1)
        if probe.last != seen:
            seen = probe.last
            samples.append(sample())
            if seen[1] + 1 >= steps:
                break
        elif (time.monotonic() - probe.last[0] > stall_s or probe.sim.get("finished") == "True" or died()):
            break
    return samples


def bench_lockstep_config(steps: int = 4000, scenario: str = "thesis_5_4_3", *, config: str = "separate",
                          domain_id: int | None = None, keep_dir: str | None = None, check_equal: bool = False,
                          reference=None, startup_timeout_s: float = 90.0, stall_s: float = 15.0,
                          log=None) -> dict:
    """One lockstep run of ``steps`` steps in ``config`` ("separate", "composed", "all" or
    "split", as run_all.sh --lockstep [--composed ...]); the figures of the module docstring.
    ``reference``: an :func:`offline_reference` of the same scenario and steps (computed here
    when ``check_equal`` and not given). ``stall_s``: no new step for that long ends the run (a
    healthy step takes ms; a timed-out one phantom_sim's ``lockstep_timeout_s``, 1 s)."""
    say = log or (lambda *a: None)
    if steps < 2:
        raise ValueError(f"lockstep bench: steps {steps}: expected at least 2")
    cfg = load_scenario(scenario)
    if cfg.data.get("type") != "bilateral":
        raise ValueError(f"lockstep bench: {scenario} is not a bilateral scenario")
    dt_ns = int(round(cfg.dt * 1e9))
    work = _work_dir(keep_dir)
    shutil.rmtree(work / SESSION, ignore_errors=True)
    domain = int(os.environ.get("ROS_DOMAIN_ID", 0)) if domain_id is None else domain_id
    procs = _probe_sees_step_0(graph_processes(config, scenario, mode="lockstep", bag_dir=str(work),
                                               session=SESSION, max_steps=steps))
    load_start = os.getloadavg()[0]
    log_path = work / "graph.log"
    t_start = time.monotonic()
    failed = True
    try:
        with open(log_path, "w", encoding="utf-8") as logf:
            sup = Supervisor("lockstep", env={**child_env(), "ROS_DOMAIN_ID": str(domain)},
                             stop_timeout_s=STOP_TIMEOUT_S, output=logf, log=say, log_argv=False)
            probe = _ClockProbe(domain, dt_ns)
            try:
                for p in procs:                  # as run_all.sh: in order, phantom_sim waits itself
                    sup.start(p)
                t_up = _wait_graph_up(probe, procs, startup_timeout_s)
                say(f"{config}: graph up in {t_up:.1f} s; phantom_sim starts itself for {steps} steps")
                samples = _run_steps(probe, sup, steps, startup_timeout_s, stall_s)
                _drain_diagnostics(probe)
            finally:
                sup.stop_all()
                probe.close()
        load_end = os.getloadavg()[0]
        pids = {name: p.pid for name, p in sup.started}
        out = {"config": config, "scenario": scenario, "dt": cfg.dt, "steps_wanted": int(steps),
               **_figures(probe, samples, pids, steps, cfg.dt, t_start),
               "sim_progress_steps_per_s": _progress_rate(log_path),
               "target_steps_per_s": LOCKSTEP_TARGET_STEPS_PER_S,
               "loadavg_1min_start": load_start, "loadavg_1min_end": load_end,
               "cpu_model": _cpu_model(), "cpus": os.cpu_count(), "usable_cpus": usable_cpus(),
               "native": native.status(), "commit": _commit(),
               "pids": pids, "exit_codes": {name: p.returncode for name, p in sup.started}}
        with BagReader(work / SESSION) as bag:
            counts = dict(bag.counts)
        out["recorded"] = {t: int(n) for t, n in sorted(counts.items())}
        out["recorded_missing"] = {t: out["steps"] - int(counts.get(t, 0)) for t in PER_STEP
                                   if out["steps"] - int(counts.get(t, 0)) > 0}
        if check_equal:
            ref = reference if reference is not None else offline_reference(scenario, steps)
            out.update(compare_with_offline(work / SESSION, ref[1], cfg.dt))
            out["offline_wall_s"] = ref[2]
        out["bag"] = str(work / SESSION) if keep_dir else None
        out["log"] = str(log_path) if keep_dir else None
        failed = False
        return out
    finally:
        if failed:
            say(f"{config}: failed; the nodes' log and the bag are in {work}")
        elif not keep_dir:
            shutil.rmtree(work, ignore_errors=True)


def _figures(probe: _ClockProbe, samples, pids: dict[str, int], steps: int, dt: float, t_start: float) -> dict:
    sim = probe.sim
    counts = {k: int(v) for k, v in sim.items()
              if (k in ("steps", "diverged", "relay_tick_timeouts") or k.startswith(("torque_", "lockstep_timeouts_")))
              and v.lstrip("-").isdigit()}
    by_side = {s: counts.get(f"lockstep_timeouts_{s}", 0) for s in SIDES}
    # phantom_sim's, and a controller's where it waits for the relay's tick itself
    ticks = {"/phantom_sim": counts.get("relay_tick_timeouts", 0)}
    for s in SIDES:
        v = probe.diags.get(f"/{s}/controller", {}).get("relay_tick_timeouts")
        if v is not None and v.isdigit():
            ticks[f"/{s}/controller"] = int(v)
    (t0, k0), (t1, k1) = probe.first, probe.last
    wall = t1 - t0
    rate = (k1 - k0) / wall if wall > 0 else float("nan")
    cpu, window = _cpu_percent([(t, c) for t, c, _ in samples], pids)
    window_steps = samples[-1][2] - samples[0][2]
    per_step = {n: (v * window * 1e4 / window_steps if window_steps > 0 else float("nan")) for n, v in cpu.items()}
    return {
        "steps": counts.get("steps", 0),
        "finished": sim.get("finished") == "True",
        "first_step": int(k0), "last_step": int(k1), "clock_received": probe.clocks,
        "wall_s": wall,
        "steps_per_s": rate,
        "realtime_factor": rate * dt,
        "startup_s": t0 - t_start,
        "cpu_percent": cpu,
        "cpu_window_s": window,
        "cpu_us_per_step": per_step,
        "cpu_us_per_step_sum": float(sum(per_step.values())),
        "lockstep_timeouts": int(sum(by_side.values())),
        "lockstep_timeouts_by_side": by_side,
        "relay_tick_timeouts": int(sum(ticks.values())),
        "relay_tick_timeouts_by_node": ticks,
        "sim_counts": counts,
    }


def bench_lockstep(steps: int = 4000, scenario: str = "thesis_5_4_3", *, config: str = "separate",
                   domain_id: int | None = None, keep_dir: str | None = None, check_equal: bool = False,
                   startup_timeout_s: float = 90.0, log=None) -> dict:
    """:func:`bench_lockstep_config` for every configuration ``config`` names
    (:func:`eaob_teleop.bench.graph_configs`: one name, "both", "every" or a comma-separated
    list), one after the other; the offline reference (``check_equal``) computed once. Returns
    ``{"steps", "scenario", "configs": [...], "loadavg_1min_start", "loadavg_1min_end",
    "cpu_model", "cpus", "native", "commit", CONFIG: {figures}, ...}``; with ``keep_dir`` each
    configuration keeps its bag and log in ``keep_dir/CONFIG``."""
    configs = graph_configs(config)
    out: dict = {"steps": int(steps), "scenario": scenario, "configs": list(configs),
                 "loadavg_1min_start": os.getloadavg()[0], "cpu_model": _cpu_model(), "cpus": os.cpu_count(),
                 "usable_cpus": usable_cpus(), "native": native.status(), "commit": _commit()}
    ref = None
    if check_equal:
        if log:
            log(f"offline reference: {scenario}, {steps} samples")
        ref = offline_reference(scenario, steps)
    out.update(run_each_config(configs, lambda c: bench_lockstep_config(
        steps, scenario, config=c, domain_id=domain_id,
        keep_dir=None if keep_dir is None else os.path.join(keep_dir, c),
        check_equal=check_equal, reference=ref, startup_timeout_s=startup_timeout_s, log=log), log))
    out["loadavg_1min_end"] = os.getloadavg()[0]
    return out
