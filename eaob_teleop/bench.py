"""Benchmarks behind ``eaob-bench`` (DESIGN "Performance"). Figures are medians of per-step wall
times measured in one process, so ratios compare like with like on the same machine and load.

``observer``: IEAOB-1 on phantom_omni_3dof (25 states), standard and UD forms, against filterpy's
ExtendedKalmanFilter driven by the same model functions (the same ``IEAOB.jacobian``/``f``/
``transition`` for Phi and Gamma) on the same data. A step includes evaluating the model and its
Jacobian for all three.
"""

from __future__ import annotations

import os
import signal
import sys
import time

import numpy as np

__all__ = ["bench_observer", "bench_scenario", "bench_graph", "bench_graph_config", "graph_configs",
           "observer_data"]


def _default_sigint() -> None:
    """In a child before exec: SIGINT back to its default (see :func:`bench_graph`'s start)."""
    signal.signal(signal.SIGINT, signal.SIG_DFL)


def observer_data(steps: int, seed: int = 0, noise_std: float = 1e-2) -> tuple[np.ndarray, np.ndarray]:
    """Encoder samples and applied torques of the simulated Phantom (thesis 5.3 setting).

    The true phantom_omni_3dof (converged parameters, 5.3) tracks 0.5 sin t on all joints
    under PD control with gravity compensation, integrated by RK4 at 1 kHz; the encoder adds
    Gaussian noise. So the observer sees physically consistent data, as in the scenario.
    """
    from .models import make_model

    model = make_model("phantom_omni_3dof")
    theta = model.theta_nominal
    rng = np.random.default_rng(seed)
    dt = 1e-3
    q = np.zeros(3)
    qd = np.zeros(3)
    ys = np.empty((steps, 3))
    taus = np.empty((steps, 3))
    Kp, Kd = np.array([1.6, 6.4, 6.4]) * 0.05, np.array([0.08, 0.16, 0.16]) * 0.05

    def acc(q_, qd_, tau_):
        return model.forward_dynamics(q_, qd_, tau_, theta)

    for k in range(steps):
        t = k * dt
        ys[k] = q + rng.normal(0.0, noise_std, 3)
        qref, qdref = 0.5 * np.sin(t) * np.ones(3), 0.5 * np.cos(t) * np.ones(3)
        tau = Kp * (qref - q) + Kd * (qdref - qd) + model.gravity(q, theta)
        taus[k] = tau
        k1q, k1v = qd, acc(q, qd, tau)
        k2q, k2v = qd + 0.5 * dt * k1v, acc(q + 0.5 * dt * k1q, qd + 0.5 * dt * k1v, tau)
        k3q, k3v = qd + 0.5 * dt * k2v, acc(q + 0.5 * dt * k2q, qd + 0.5 * dt * k2v, tau)
        k4q, k4v = qd + dt * k3v, acc(q + dt * k3q, qd + dt * k3v, tau)
        q = q + dt / 6 * (k1q + 2 * k2q + 2 * k3q + k4q)
        qd = qd + dt / 6 * (k1v + 2 * k2v + 2 * k3v + k4v)
    # causal order: y_k pairs with the torque applied over [k-1, k]
    tau_prev = np.vstack([np.zeros((1, 3)), taus[:-1]])
    return ys, tau_prev


def _thesis_5_3_ieaob(form: str, kernel: str | None = None):
    """IEAOB-1 of thesis_5_3: Table 5.1 x0, Q, R; P0 relative to the parameter magnitudes."""
    from .estimation.ieaob import IEAOB
    from .models import make_model
    from .models.phantom_omni_3dof import FRICTION_TABLE_5_1, THETA_TABLE_5_1

    model = make_model("phantom_omni_3dof")
    theta0 = np.asarray(THETA_TABLE_5_1, dtype=float)
    Q = [1e-7] * 3 + [1e-4] * 3 + [1e-7] * 10 + [1e-8] * 6 + [5e-7] * 3   # Table 5.1
    P0 = np.r_[[1e-4] * 6, (0.25 * theta0) ** 2, [4e-6] * 6, [1e-4] * 3]
    return IEAOB(model, form=form, R=[1e-4] * 3, Q=Q, P0=P0, theta=theta0,
                 vv=FRICTION_TABLE_5_1["vv"], vc=FRICTION_TABLE_5_1["vc"], kernel=kernel)


class _FilterpyIEAOB:
    """filterpy's EKF with the IEAOB's model functions: same Phi, Gamma Q Gamma^T, H, R."""

    def __init__(self, template) -> None:
        from filterpy.kalman import ExtendedKalmanFilter

        self.t = template
        self.ekf = ExtendedKalmanFilter(dim_x=template.nx, dim_z=template.n)
        self.ekf.x = template.x0.copy()
        self.ekf.P = template.P0.copy()
        self.ekf.R = template.R.copy()
        self.H = np.zeros((template.n, template.nx))
        self.H[:, : template.n] = np.eye(template.n)
        self._x_pred = None
        self.ekf.predict_x = self._predict_x
        self._hj = lambda x: self.H
        self._hx = lambda x: self.H @ x

    def _predict_x(self, u=0):
        self.ekf.x = self._x_pred

    def step(self, y, tau, dt):
        t, ekf = self.t, self.ekf
        lin, Fqd = t.jacobian(ekf.x, tau)
        self._x_pred = ekf.x + t.f(ekf.x, lin.qdd) * dt
        Phi, Gamma = t.transition(Fqd, dt)
        ekf.F = Phi
        ekf.Q = Gamma @ t.Q @ Gamma.T
        ekf.predict()
        ekf.update(y, HJacobian=self._hj, Hx=self._hx)
        return ekf.x


def _time_steps(step, y, tau, dt: float) -> np.ndarray:
    out = np.empty(len(y))
    clock = time.perf_counter_ns
    for k in range(len(y)):
        t0 = clock()
        step(y[k], tau[k], dt)
        out[k] = clock() - t0
    return out * 1e-3


def bench_observer(steps: int = 4000, rounds: int = 3, seed: int = 0) -> dict:
    """Median microseconds per step for IEAOB-1 standard, UD, and filterpy (DESIGN keys)."""
    from .estimation import ud

    y, tau = observer_data(steps, seed)
    dt = 1e-3
    samples = {"ieaob1_us": [], "ud_ieaob1_us": [], "filterpy_us": []}
    for _ in range(rounds):  # interleave so drifts in machine load hit all three alike
        std = _thesis_5_3_ieaob("standard")
        udf = _thesis_5_3_ieaob("ud")
        fp = _FilterpyIEAOB(_thesis_5_3_ieaob("standard"))
        std.step(y[0], tau[0], dt)
        udf.step(y[0], tau[0], dt)
        fp.ekf.x[:3] = y[0]
        samples["ieaob1_us"].append(_time_steps(std.step, y[1:], tau[1:], dt))
        samples["ud_ieaob1_us"].append(_time_steps(udf.step, y[1:], tau[1:], dt))
        samples["filterpy_us"].append(_time_steps(fp.step, y[1:], tau[1:], dt))
    med = {k: float(np.median(np.concatenate(v))) for k, v in samples.items()}
    return {
        "model": "phantom_omni_3dof",
        "states": 25,
        **med,
        "speedup_vs_filterpy": med["filterpy_us"] / med["ieaob1_us"],
        "ud_over_standard": med["ud_ieaob1_us"] / med["ieaob1_us"],
        "kernel": ud.KERNEL,
        "steps": steps * rounds,
    }


#: the per-step calls ``bench_scenario(components=True)`` times: (module, class, method, label)
SCENARIO_COMPONENTS = (
    ("eaob_teleop.estimation.ieaob", "IEAOB", "step", "observer"),
    ("eaob_teleop.sim.sensors", "Encoder", "measure", "encoder"),
    ("eaob_teleop.control._common", "BilateralLaw", "torque", "law"),
    ("eaob_teleop.sim.plant", "Plant", "step", "plant"),
    ("eaob_teleop.network.channel", "Channel", "send", "channel"),
    ("eaob_teleop.network.channel", "Channel", "latest", "channel"),
    ("eaob_teleop.sim.runner", "Recorder", "estimate", "recording"),
    ("eaob_teleop.sim.plant", "Plant", "env_series", "truth_after_run"),
)


def _timed_components(totals: dict):
    """Context: wrap the methods of :data:`SCENARIO_COMPONENTS` with a perf_counter_ns timer
    that adds into ``totals[label]``; restores the classes on exit."""
    import contextlib
    import importlib

    @contextlib.contextmanager
    def ctx():
        saved = []
        clock = time.perf_counter_ns
        try:
            for mod, cls_name, meth, label in SCENARIO_COMPONENTS:
                cls = getattr(importlib.import_module(mod), cls_name)
                orig = cls.__dict__[meth]
                totals.setdefault(label, 0)

                def wrapper(*a, _f=orig, _label=label, **kw):
                    t0 = clock()
                    try:
                        return _f(*a, **kw)
                    finally:
                        totals[_label] += clock() - t0

                saved.append((cls, meth, orig))
                setattr(cls, meth, wrapper)
            yield totals
        finally:
            for cls, meth, orig in reversed(saved):
                setattr(cls, meth, orig)

    return ctx()


def bench_scenario(name: str = "phantom_3dof_delayed", duration_s: float | None = 4.0,
                   profile: bool = False, repeats: int = 3, baseline: bool = True,
                   components: bool = False) -> dict:
    """Wall seconds per simulated second of the bilateral runner on ``name`` (one process, one
    core) over ``duration_s`` simulated seconds (None: the file's duration), the median of
    ``repeats`` runs; with ``baseline`` as many runs of the reference paths
    (``run_bilateral(reference=True)``: Python RK4 plants, numpy IEAOB step) interleaved with them
    in this process, and their ratio (``speedup_vs_baseline``), which load on the machine affects
    far less than the absolute figure. ``components``: one more (instrumented, so slower) run
    with the per-step calls of :data:`SCENARIO_COMPONENTS` timed, in us per step
    (``other`` is the rest of the loop: packets, checks, recording of the plant state).
    ``profile``: the top of a cProfile (tottime) as text."""
    import os
    import statistics

    from .scenario import load_scenario
    from .sim.bilateral import run_bilateral

    overrides = [] if duration_s is None else [f"duration_s={duration_s}"]
    cfg = load_scenario(name, overrides)
    out: dict = {"name": name}
    if profile:
        import cProfile
        import io
        import pstats

        pr = cProfile.Profile()
        pr.enable()
        run_bilateral(cfg, progress=False)
        pr.disable()
        buf = io.StringIO()
        pstats.Stats(pr, stream=buf).sort_stats("tottime").print_stats(15)
        out["profile"] = buf.getvalue()
    load0 = os.getloadavg()[0]
    fast, ref = [], []
    res = None
    for _ in range(max(1, int(repeats))):    # interleaved: a change of load hits both alike
        t0 = time.perf_counter()
        res = run_bilateral(cfg, progress=False)
        fast.append(time.perf_counter() - t0)
        if baseline:
            t0 = time.perf_counter()
            run_bilateral(cfg, progress=False, reference=True)
            ref.append(time.perf_counter() - t0)
    sim = max(res.t_end_s, 1e-9)
    steps = max(res.t.shape[0], 1)
    wall = statistics.median(fast)
    out.update({"wall_s_per_sim_s": wall / sim, "sim_s": sim, "wall_s": wall, "stable": res.stable,
                "us_per_step": 1e6 * wall / steps, "runs": len(fast),
                "wall_s_per_sim_s_runs": [w / sim for w in fast]})
    if baseline:
        wref = statistics.median(ref)
        out.update({"baseline": "run_bilateral(reference=True): Python RK4 plants, numpy IEAOB step",
                    "baseline_wall_s_per_sim_s": wref / sim,
                    "baseline_wall_s_per_sim_s_runs": [w / sim for w in ref],
                    "speedup_vs_baseline": statistics.median(r / f for r, f in zip(ref, fast))})
    if components:
        totals: dict = {}
        with _timed_components(totals):
            t0 = time.perf_counter()
            r2 = run_bilateral(cfg, progress=False)
            w2 = time.perf_counter() - t0
        n2 = max(r2.t.shape[0], 1)
        comp = {k: v * 1e-3 / n2 for k, v in totals.items()}
        comp["total_instrumented"] = 1e6 * w2 / n2
        comp["other"] = comp["total_instrumented"] - sum(v for k, v in totals.items()) * 1e-3 / n2
        out["components_us_per_step"] = comp
    out["loadavg_1min"] = [load0, os.getloadavg()[0]]
    return out


# --- graph ----------------------------------------------------------------------------------------

#: the realtime control period counted late (s); DESIGN "late_periods_fraction"
LATE_PERIOD_S = 1.5e-3


def _proc_ticks(pid: int) -> int | None:
    """utime + stime of ``pid`` in clock ticks (/proc/<pid>/stat), None once it is gone."""
    try:
        with open(f"/proc/{pid}/stat", encoding="ascii") as fh:
            fields = fh.read().rsplit(")", 1)[1].split()
    except OSError:
        return None
    return int(fields[11]) + int(fields[12])        # fields 14 and 15 of stat(5)


def _device_fit(scenario: str, device_yaml) -> list[str]:
    """The ``-p`` overrides that fit a device parameter file to the scenario's joint count (what
    scripts/_launch.sh ``_device_fit`` does)."""
    import yaml

    from .scenario import load_scenario

    n = load_scenario(scenario).build_model().n
    p = next(iter(yaml.safe_load(open(device_yaml, encoding="utf-8")).values()))["ros__parameters"]
    if len(p["joint_names"]) == n:
        return []
    f = lambda v: "[" + ",".join([repr(float(v))] * n) + "]"  # noqa: E731
    return ["-p", "joint_names:=[" + ",".join(f"joint{i + 1}" for i in range(n)) + "]",
            "-p", f"torque_limits:={f(p['torque_limits'][0])}", "-p", f"damping:={f(p['damping'][0])}"]


def _site_node_args(scenario: str, config_dir) -> dict:
    """{side: [(kind, ROS args after --ros-args), ...]} of each site's device, observer and
    controller: scripts/_launch.sh ``_site_args`` (realtime, so no ``use_sim_time``)."""
    c = config_dir
    out = {}
    for side in ("master", "slave"):
        out[side] = [
            ("device", ["--params-file", f"{c}/device_{side}.yaml", "-r", f"__ns:=/{side}",
                        *_device_fit(scenario, f"{c}/device_{side}.yaml")]),
            ("observer", ["-r", f"__ns:=/{side}", "-p", f"role:={side}", "-p", f"scenario:={scenario}"]),
            ("controller", ["--params-file", f"{c}/controller_{side}.yaml", "-r", f"__ns:=/{side}",
                            "-p", f"scenario:={scenario}"]),
        ]
    return out


#: the graph configurations ``bench_graph`` measures: one process per node; each site composed
#: (5 processes); every node in one process; two processes pinned to one CPU each
GRAPH_CONFIGS = ("separate", "composed", "all", "split")
#: ``--config`` words that name several configurations (run one after the other, in this order)
GRAPH_CONFIG_SETS = {"both": ("separate", "composed"), "every": GRAPH_CONFIGS}
#: configurations whose phantom_sim shares a process with other nodes: it cannot be started
#: last, so it waits for the graph itself (``realtime_wait_graph``) before its first sample
SELF_GATED = ("all", "split")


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


def _graph_commands(scenario: str, bag_dir: str, session: str, max_steps: int, config_dir,
                    config: str = "separate") -> list:
    """(name, fully qualified nodes, argv) of the graph's processes, in scripts/run_all.sh's start
    order (recorder, relay, master site, slave site; the simulator last). ``config``:

    - "separate": one process per node (run_all.sh --realtime); the simulator is started last,
      apart, once the recorder is subscribed;
    - "composed": each site's device, observer and controller in one ``site`` process with the
      same node argument lists (run_all.sh --realtime --composed, _launch.sh ``start_site``);
    - "all": every node in one ``site`` process (run_all.sh --composed all, scripts/_composed.sh);
    - "split": ``recorder+relay`` pinned to CPU 1, then ``sim+sites`` (phantom_sim and both
      sites) pinned to CPU 0 (run_all.sh --composed split).

    phantom_sim waits for the graph itself before its first sample (``realtime_wait_graph``,
    ``lockstep_wait_graph``, ``lockstep_wait_recorder``: the recorder listening on every topic
    that has a publisher, its own included); in "all" and "split" it shares the last process."""
    if config not in GRAPH_CONFIGS:
        raise ValueError(f"graph config {config!r}: one of {', '.join(GRAPH_CONFIGS)}")
    c = config_dir
    recorder = ["-p", f"bag_dir:={bag_dir}", "-p", f"session:={session}"]
    relay = ["--params-file", f"{c}/delay_relay.yaml", "-p", f"scenario:={scenario}"]
    sim = ["--params-file", f"{c}/phantom_sim.yaml", "-p", f"scenario:={scenario}", "-p", "mode:=realtime",
           "-p", f"max_steps:={max_steps}"]
    sites = _site_node_args(scenario, config_dir)
    # the first sample only once the recorder listens on every topic (phantom_sim's included)
    sim = [*sim, "-p", "realtime_wait_graph:=true", "-p", "lockstep_wait_graph:=true",
           "-p", "lockstep_wait_recorder:=true"]
    if config in SELF_GATED:
        io = [("recorder", recorder), ("delay_relay", relay)]
        ctl = [*sites["master"], *sites["slave"], ("phantom_sim", sim)]

        def site(name, nodes, cpus=None):
            argv = ["site", *([] if cpus is None else ["--cpus", cpus])]
            fqs = []
            for kind, args in nodes:
                argv += ["--node", kind, "--ros-args", *args]
                ns = next((a.split(":=", 1)[1] for a in args if a.startswith("__ns:=")), "")
                fqs.append(f"{ns}/{kind}")
            return (name, tuple(fqs), argv)

        if config == "all":
            return [site("all", [*io, *ctl])]
        pin = (os.cpu_count() or 1) >= 2
        return [site("recorder+relay", io, "1" if pin else None),
                site("sim+sites", ctl, "0" if pin else None)]
    out = [("recorder", ("/recorder",), ["recorder", "--ros-args", *recorder]),
           ("delay_relay", ("/delay_relay",), ["delay_relay", "--ros-args", *relay])]
    for side, nodes in sites.items():
        if config == "composed":
            argv = ["site"]
            for kind, args in nodes:
                argv += ["--node", kind, "--ros-args", *args]
            out.append((f"{side}/site", tuple(f"/{side}/{kind}" for kind, _ in nodes), argv))
        else:
            out += [(f"{side}/{kind}", (f"/{side}/{kind}",), [kind, "--ros-args", *args])
                    for kind, args in nodes]
    out.append(("phantom_sim", ("/phantom_sim",), ["phantom_sim", "--ros-args", *sim]))
    return out


def _pctl(v, q: float) -> float:
    return float(np.percentile(v, q)) if len(v) else float("nan")


def bench_graph(seconds: float = 10.0, scenario: str = "thesis_5_4_3", *, config: str = "both",
                domain_id: int | None = None, keep_dir: str | None = None,
                startup_timeout_s: float = 90.0, log=None) -> dict:
    """:func:`bench_graph_config` for every configuration ``config`` names (:func:`graph_configs`:
    "separate", "composed", "all", "split", "both" = separate then composed, "every" = all four,
    or a comma-separated list), one after the other. Returns the DESIGN ``graph`` keys of the
    last configuration run (the composed one with "both") at the top level, plus every run's full
    figures under its configuration's name: ``{..., "separate": {...}, "composed": {...}}``.
    With ``keep_dir`` each configuration keeps its bag and log in ``keep_dir/CONFIG``."""
    import os

    configs = graph_configs(config)
    runs: dict[str, dict] = {}
    for i, c in enumerate(configs):
        if i:
            time.sleep(2.0)         # the previous graph's participants leave discovery
        if log:
            log(f"configuration {c}")
        runs[c] = bench_graph_config(seconds, scenario, config=c, domain_id=domain_id,
                                     keep_dir=None if keep_dir is None else os.path.join(keep_dir, c),
                                     startup_timeout_s=startup_timeout_s, log=log)
    return {**runs[configs[-1]], **runs}


def bench_graph_config(seconds: float = 10.0, scenario: str = "thesis_5_4_3", *, config: str = "separate",
                       domain_id: int | None = None, keep_dir: str | None = None,
                       startup_timeout_s: float = 90.0, log=None) -> dict:
    """The node suite in realtime at 1 kHz for ``seconds`` in one configuration, as
    scripts/run_all.sh --realtime starts it (both sites, the relay, the recorder, one phantom_sim
    for both devices): "separate", one process per node, "composed" (``--composed``), each
    site's device, observer and controller in one ``site`` process on one EventsExecutor, "all"
    or "split" (below); measured from outside (DESIGN "Performance", ``graph``).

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
      is ``all``, "split" ``sim+sites`` and ``recorder+relay``.

    "all" (``run_all.sh --composed all``): every node in one ``site`` process; "split"
    (``--composed split``): phantom_sim and both sites in one process pinned to CPU 0, recorder
    and relay in one pinned to CPU 1. In these phantom_sim shares a process and waits for the
    graph itself (``realtime_wait_graph``: the recorder subscribed to its topics) before its first
    sample. Otherwise the graph starts with the simulator last and only once the recorder is
    subscribed to every topic (``truth`` has no other subscriber: the probe holds a placeholder subscription until the
    recorder has its own), so no sample is published before the recorder could take it.
    """
    import os
    import shutil
    import signal
    import subprocess
    import tempfile
    import time as _time
    from pathlib import Path

    say = log or (lambda *a: None)
    root = Path(__file__).resolve().parents[1]
    config_dir = root / "config" / "nodes"
    bindir = Path(sys.executable).parent
    dt = 1e-3
    from .scenario import load_scenario

    cfg = load_scenario(scenario)
    if cfg.data.get("type") != "bilateral":
        raise ValueError(f"graph bench: {scenario} is not a bilateral scenario")
    dt = cfg.dt
    max_steps = int(round(seconds / dt))
    work = Path(keep_dir) if keep_dir else Path(tempfile.mkdtemp(prefix="eaob_graph_"))
    work.mkdir(parents=True, exist_ok=True)
    session = "graph"
    if (work / session).exists():
        shutil.rmtree(work / session)
    if domain_id is None:
        domain_id = int(os.environ.get("ROS_DOMAIN_ID", 0))
    env = dict(os.environ)
    env.update(ROS_DOMAIN_ID=str(domain_id), PYTHONUNBUFFERED="1",
               ROS_AUTOMATIC_DISCOVERY_RANGE=env.get("ROS_AUTOMATIC_DISCOVERY_RANGE", "LOCALHOST"),
               PATH=f"{bindir}:{env.get('PATH', '')}")
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    cmds = _graph_commands(scenario, str(work), session, max_steps, config_dir, config)
    procs: list[tuple[str, subprocess.Popen]] = []
    logf = open(work / "graph.log", "w", encoding="utf-8")

    def start(name, argv):
        exe = shutil.which(argv[0], path=env["PATH"])
        if exe is None:
            raise RuntimeError(f"executable {argv[0]} not found; run: bash scripts/setup.sh")
        # SIGINT at its default in the child: the graph is stopped with SIGINT, and a benchmark
        # started where SIGINT is ignored (a background job) would hand the ignoring on
        p = subprocess.Popen([exe, *argv[1:]], env=env, stdout=logf, stderr=subprocess.STDOUT,
                             start_new_session=True, preexec_fn=_default_sigint)
        procs.append((name, p))
        say(f"started {name} (pid {p.pid})")

    import rclpy
    from diagnostic_msgs.msg import DiagnosticArray
    from rclpy.qos import QoSProfile, ReliabilityPolicy
    from sensor_msgs.msg import JointState

    from .nodes._common import make_executor

    prev_domain = os.environ.get("ROS_DOMAIN_ID")
    os.environ["ROS_DOMAIN_ID"] = str(domain_id)
    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    if prev_domain is None:
        os.environ.pop("ROS_DOMAIN_ID", None)
    else:
        os.environ["ROS_DOMAIN_ID"] = prev_domain
    probe = rclpy.create_node("_graph_bench_probe", context=ctx)
    ex = make_executor("events", context=ctx)
    ex.add_node(probe)
    sides = ("master", "slave")
    lat: dict[str, list[int]] = {s: [] for s in sides}
    last_torque = [0.0]
    diags: dict[str, dict[str, str]] = {}

    def on_torque(side, msg):
        now = _time.time_ns()
        st = msg.header.stamp.sec * 1_000_000_000 + msg.header.stamp.nanosec
        lat[side].append(now - st)
        last_torque[0] = _time.monotonic()

    def on_diag(msg):
        for s in msg.status:
            diags[s.name] = {kv.key: kv.value for kv in s.values}

    rel = QoSProfile(depth=1000, reliability=ReliabilityPolicy.RELIABLE)
    subs = [probe.create_subscription(JointState, f"/{s}/hw/torque", lambda m, s=s: on_torque(s, m), rel)
            for s in sides]
    subs.append(probe.create_subscription(DiagnosticArray, "/diagnostics", on_diag, rel))
    # (not with a self-gated simulator: it counts truth subscribers to know the recorder is in)
    gated = config in SELF_GATED
    placeholders = [] if gated else [probe.create_subscription(JointState, f"/{s}/truth", lambda m: None, 10)
                                     for s in sides]

    def spin_for(t_s: float, until=None) -> bool:
        t_end = _time.monotonic() + t_s
        while _time.monotonic() < t_end:
            ex.spin_once(timeout_sec=0.01)
            if until is not None and until():
                return True
        return False

    def graph_nodes() -> set[str]:
        return {(ns.rstrip("/") + "/" + n) for n, ns in probe.get_node_names_and_namespaces()}

    def recorder_has(topics) -> bool:
        for t in topics:
            if not any(i.node_name == "recorder" for i in probe.get_subscriptions_info_by_topic(t)):
                return False
        return True

    data_topics = [f"/{s}/{t}" for s in sides for t in
                   ("hw/encoder", "truth", "hw/torque", "joint_states", "estimate", "torque_cmd",
                    "outbound", "inbound")]
    result: dict = {}
    samples: list[tuple[float, dict[int, int | None]]] = []
    try:
        if gated:
            # phantom_sim shares the last process and waits for the graph (recorder included)
            # itself before its first sample; every process starts at once
            for name, fq, argv in cmds:
                start(name, argv)
            want = {fq for _, fqs, _ in cmds for fq in fqs}
            t0 = _time.monotonic()
            if not spin_for(startup_timeout_s, lambda: want <= graph_nodes()):
                raise RuntimeError(f"graph did not come up: missing {sorted(want - graph_nodes())}")
            say(f"graph up in {_time.monotonic() - t0:.1f} s; phantom_sim starts itself for {seconds:g} s")
        else:
            for name, fq, argv in cmds[:-1]:
                start(name, argv)
            want = {fq for _, fqs, _ in cmds[:-1] for fq in fqs}
            t0 = _time.monotonic()
            if not spin_for(startup_timeout_s, lambda: want <= graph_nodes()):
                raise RuntimeError(f"graph did not come up: missing {sorted(want - graph_nodes())}")
            # every data topic but the simulator's has its publisher now, and the recorder
            # subscribes to a topic once it has one (its QoS is the publishers'); phantom_sim's own
            # topics it waits for itself (realtime_wait_graph + lockstep_wait_recorder)
            others = [t for t in data_topics if not t.endswith(("/hw/encoder", "/truth"))]
            if not spin_for(30.0, lambda: recorder_has(others)):
                missing = [t for t in others if not recorder_has([t])]
                raise RuntimeError(f"recorder did not subscribe to {missing}")
            for p in placeholders:
                probe.destroy_subscription(p)
            spin_for(0.5)
            say(f"graph up in {_time.monotonic() - t0:.1f} s; starting phantom_sim for {seconds:g} s")
            start(cmds[-1][0], cmds[-1][2])
        pids = {name: p.pid for name, p in procs}
        if not spin_for(startup_timeout_s, lambda: last_torque[0] > 0):
            raise RuntimeError("no hw/torque from the graph after phantom_sim started")
        samples.append((_time.monotonic(), {pid: _proc_ticks(pid) for pid in pids.values()}))
        last_sample_torque = last_torque[0]
        # run until phantom_sim has published max_steps samples (torque stops)
        t_run_end = _time.monotonic() + seconds * 3 + 30
        while _time.monotonic() < t_run_end:
            spin_for(0.1)
            if last_torque[0] != last_sample_torque:
                last_sample_torque = last_torque[0]
                samples.append((_time.monotonic(), {pid: _proc_ticks(pid) for pid in pids.values()}))
            elif _time.monotonic() - last_torque[0] > 0.5:
                break
        # the last 1 Hz diagnostics of every node, after the graph has drained
        sim_done = lambda: diags.get("/phantom_sim", {}).get("finished") == "True"  # noqa: E731
        spin_for(5.0, sim_done)
        spin_for(2.5)
    finally:
        for name, p in reversed(procs):
            if p.poll() is None:
                p.send_signal(signal.SIGINT)
                try:
                    p.wait(timeout=10)
                except subprocess.TimeoutExpired:
                    say(f"{name} did not stop within 10 s: SIGKILL")
                    os.killpg(p.pid, signal.SIGKILL)
                    p.wait()
        logf.close()
        ex.shutdown()
        probe.destroy_node()
        rclpy.try_shutdown(context=ctx)

    # --- figures ---------------------------------------------------------------------------
    hz = os.sysconf("SC_CLK_TCK")
    (ta, ca), (tb, cb) = samples[0], samples[-1]
    wall = max(tb - ta, 1e-9)
    cpu = {}
    for name, pid in pids.items():
        if ca.get(pid) is not None and cb.get(pid) is not None:
            cpu[name] = 100.0 * (cb[pid] - ca[pid]) / hz / wall
        else:
            cpu[name] = float("nan")
    latency = {}
    for s in sides:
        v = np.asarray(lat[s], dtype=float) * 1e-3
        latency[s] = {"p50": _pctl(v, 50), "p99": _pctl(v, 99), "max": float(v.max()) if len(v) else float("nan"),
                      "n": int(len(v))}
    sim = diags.get("/phantom_sim", {})
    # the simulator's own measure (what reaches the plant); the probe's when it has none
    sim_lat = {}
    for s in sides:
        try:
            sim_lat[s] = {k: float(sim[f"torque_latency_{k}_us_{s}"]) for k in ("p50", "p99", "max")}
            sim_lat[s]["n"] = int(sim[f"torque_latency_n_{s}"])
        except (KeyError, ValueError):
            sim_lat[s] = dict(latency[s])
    steps = int(sim.get("steps", 0))
    overruns = int(sim.get("realtime_overruns", 0))
    sent: dict[str, int] = {}
    for s in sides:
        sent[f"/{s}/hw/encoder"] = sent[f"/{s}/truth"] = steps
        c = diags.get(f"/{s}/controller", {})
        if "torques" in c:
            sent[f"/{s}/torque_cmd"] = int(c["torques"])
        if "packets_sent" in c:
            sent[f"/{s}/outbound"] = int(c["packets_sent"])
        # what the probe or the simulator received, the larger: a lower bound of what was sent
        sent[f"/{s}/hw/torque"] = max(latency[s]["n"], sim_lat[s]["n"])
    r = diags.get("/delay_relay", {})
    for direction, dst in (("master_to_slave", "slave"), ("slave_to_master", "master")):
        if f"{direction}_delivered" in r:
            sent[f"/{dst}/inbound"] = int(r[f"{direction}_delivered"])
    from .bag.reader import BagReader

    bag_path = work / session
    counts = dict(BagReader(bag_path).counts)
    lost_by_topic = {t: max(0, n - int(counts.get(t, 0))) for t, n in sorted(sent.items())}
    # stability in realtime: the slave's and master's true positions stay bounded
    q_max = {}
    for s in sides:
        qs = [max(abs(x) for x in m.msg.position)
              for m in BagReader(bag_path).decoded_messages(f"/{s}/truth")]
        q_max[s] = float(max(qs)) if qs else float("nan")
    result = {
        "config": config,
        "scenario": scenario,
        "seconds": seconds,
        "latency_us": {s: {"p50": sim_lat[s]["p50"], "p99": sim_lat[s]["p99"]} for s in sides},
        "latency_max_us": {s: sim_lat[s]["max"] for s in sides},
        "latency_n": {s: sim_lat[s]["n"] for s in sides},
        "latency_probe_us": {s: {"p50": latency[s]["p50"], "p99": latency[s]["p99"],
                                 "max": latency[s]["max"], "n": latency[s]["n"]} for s in sides},
        "late_periods_fraction": overruns / steps if steps else float("nan"),
        "late_periods": overruns,
        "periods": steps,
        "recorded_lost": int(sum(lost_by_topic.values())),
        "recorded_lost_by_topic": lost_by_topic,
        "sent": sent,
        "recorded": {t: int(counts.get(t, 0)) for t in sorted(counts)},
        "cpu_percent": cpu,
        "cpu_window_s": wall,
        # CPU per simulated period (what a core must give per dt to hold realtime), and how fast
        # the simulation actually ran against the wall clock (1.0 = realtime)
        "cpu_us_per_period": {k: v * wall * 1e4 / steps if steps else float("nan") for k, v in cpu.items()},
        "realtime_factor": steps * dt / wall if steps else float("nan"),
        "q_abs_max": q_max,
        # phantom_sim's count of plants it stopped as diverged (it then ends the run early)
        "diverged": int(sim.get("diverged", 0)),
        # the realtime loop's plant stayed bounded (|q| < 10 rad on both sides) for every period
        "stable": bool(all(np.isfinite(v) and v < 10.0 for v in q_max.values())
                       and int(sim.get("diverged", 0)) == 0 and steps == max_steps),
        "exit_codes": {name: p.returncode for name, p in procs},
        "bag": str(bag_path),
        "log": str(work / "graph.log"),
        "cpus": os.cpu_count(),
    }
    return result


# --- graph budget -------------------------------------------------------------------------------

#: (component, class name, method) of the node callbacks and core calls the budget times
_BUDGET_METHODS = (
    ("plant (RK4 substeps, both devices)", "PhantomSimNode", "_step_devices"),
    ("simulator tick: encoders + truths", "PhantomSimNode", "_realtime_tick"),
    ("simulator torque in", "PhantomSimNode", "_on_torque"),
    ("device", "DeviceNode", "_on_encoder"),
    ("device", "DeviceNode", "_on_torque_cmd"),
    ("observer node (gate, Estimate message)", "ObserverNode", "_on_joint_states"),
    ("controller node (gates, packet, command)", "ControllerNode", "_on_estimate"),
    ("controller node (gates, packet, command)", "ControllerNode", "_on_inbound"),
    ("relay", "DelayRelayNode", "_on_packet"),
    ("relay", "DelayRelayNode", "_on_timer"),
    ("recorder callback", "RecorderNode", "_on_message"),
    ("1 Hz diagnostics, relay stats, recorder discovery", "*", "_publish_diagnostics"),
    ("1 Hz diagnostics, relay stats, recorder discovery", "DelayRelayNode", "_publish_stats"),
    ("1 Hz diagnostics, relay stats, recorder discovery", "RecorderNode", "_discover"),
)
#: per-instance core calls timed apart from their node's callback: (component, node class, path)
_BUDGET_CORE = (
    ("observer step (IEAOB)", "ObserverNode", ("est", "step")),
    ("control law", "ControllerNode", ("law", "torque")),
    ("bag write (MCAP, zstd chunks)", "RecorderNode", ("writer", "write")),
)


def _hop_cost(n: int, context_args=None) -> dict:
    """CPU microseconds per message hop in one process on the EventsExecutor: a 2-joint
    JointState published and taken by one subscriber (deserialized), and by a raw one (bytes),
    one message at a time; process CPU (every thread) / messages."""
    import rclpy
    from rclpy.qos import QoSProfile
    from sensor_msgs.msg import JointState

    from .nodes._common import make_executor

    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    out = {}
    try:
        node = rclpy.create_node("_hop_bench", context=ctx)
        ex = make_executor("events", context=ctx)
        ex.add_node(node)
        for raw in (False, True):
            got = []
            topic = f"/_hop_bench/{'raw' if raw else 'msg'}"
            pub = node.create_publisher(JointState, topic, 10)
            sub = node.create_subscription(JointState, topic, got.append, QoSProfile(depth=10), raw=raw)
            t_end = time.monotonic() + 10
            while pub.get_subscription_count() < 1 and time.monotonic() < t_end:
                ex.spin_once(timeout_sec=0.01)
            msg = JointState()
            msg.name = ["joint1", "joint2"]
            msg.position = [0.1, 0.2]
            for phase in ("warm", "timed"):
                got.clear()
                c0 = time.process_time_ns()
                for i in range(n):
                    msg.header.stamp.nanosec = i
                    pub.publish(msg)
                    while len(got) <= i:
                        ex.spin_once(timeout_sec=0.1)
                c1 = time.process_time_ns()
            out["hop_raw_us" if raw else "hop_us"] = (c1 - c0) / 1e3 / n
            node.destroy_subscription(sub)
            node.destroy_publisher(pub)
        ex.shutdown()
        node.destroy_node()
    finally:
        rclpy.try_shutdown(context=ctx)
    return out


def bench_graph_budget(seconds: float = 5.0, scenario: str = "thesis_5_4_3", *, hops: int = 3000,
                       log=None) -> dict:
    """The graph's CPU budget per control period, measured in ONE process (``--config all``:
    every node on one EventsExecutor, realtime at 1/dt for ``seconds``), against the period.

    Two runs: the plain one gives ``cpu_us_per_period`` (process CPU of every thread, DDS ones
    included, per simulated period); the second times every node callback, the core calls inside
    them (observer step, control law, bag write) and every ``publish`` (rclpy message conversion,
    CDR serialization, DDS write) on the thread clock, exclusive of what they call that is timed
    apart; what is left of the process CPU is the executor and DDS delivery (take, deserialize,
    the callbacks' dispatch, DDS threads). ``components``: {name: {"us_per_period", "calls_per_period",
    "us_per_call"}}; the timing itself adds ~1 us per timed call. ``hop_us`` / ``hop_raw_us``: one
    message hop in one process (publish + take + callback) alone. A period with more CPU than
    ``period_us`` cannot be kept by one core; two cores give at most twice that, split by process."""
    import rclpy
    from rclpy.publisher import Publisher

    from .scenario import load_scenario
    from .nodes import controller, delay_relay, device, observer, phantom_sim, recorder
    from .nodes._common import make_executor
    from .nodes.site import build_site, parse_site_args
    import tempfile
    from pathlib import Path

    say = log or (lambda *a: None)
    cfg = load_scenario(scenario)
    steps = int(round(seconds / cfg.dt))
    root = Path(__file__).resolve().parents[1]
    classes = {c.__name__: c for c in (phantom_sim.PhantomSimNode, device.DeviceNode, observer.ObserverNode,
                                       controller.ControllerNode, delay_relay.DelayRelayNode,
                                       recorder.RecorderNode)}
    tt = time.thread_time_ns
    acc: dict[str, list[int]] = {}
    stack: list[int] = []

    def timed(name, f):
        def wrapper(*a, **k):
            t0 = tt()
            stack.append(0)
            try:
                return f(*a, **k)
            finally:
                inner = stack.pop()
                d = tt() - t0
                e = acc.setdefault(name, [0, 0])
                e[0] += d - inner
                e[1] += 1
                if stack:
                    stack[-1] += d
        return wrapper

    def run(instrument: bool, work: str) -> dict:
        (_, _, argv), = _graph_commands(scenario, work, "budget", steps, root / "config" / "nodes", "all")
        _, specs = parse_site_args(argv[1:])
        saved = []
        if instrument:
            for comp, cls_name, meth in _BUDGET_METHODS:
                for cname, cls in classes.items():
                    if cls_name in ("*", cname) and meth in cls.__dict__:
                        saved.append((cls, meth, cls.__dict__[meth]))
                        setattr(cls, meth, timed(comp, cls.__dict__[meth]))
            orig_publish = Publisher.publish
            saved.append((Publisher, "publish", orig_publish))

            def publish(self, msg):
                return timed(f"publish {self.topic_name.rsplit('/', 1)[-1]}", orig_publish)(self, msg)
            Publisher.publish = publish
        ctx = rclpy.Context()
        rclpy.init(args=[], context=ctx)
        nodes: list = []
        try:
            build_site(specs, nodes, context=ctx)
            if instrument:
                for node in nodes:
                    for comp, cname, (attr, meth) in _BUDGET_CORE:
                        if type(node).__name__ == cname:
                            obj = getattr(node, attr)
                            setattr(obj, meth, timed(comp, getattr(obj, meth)))
            sim = next(n for n in nodes if isinstance(n, phantom_sim.PhantomSimNode))
            ex = make_executor("events", context=ctx)
            for node in nodes:
                ex.add_node(node)
            while sim.k < 0:                        # until the first sample (graph up)
                ex.spin_once(timeout_sec=0.05)
            acc.clear()
            c0, w0 = time.process_time_ns(), time.monotonic()
            while not sim.finished:
                ex.spin_once(timeout_sec=0.1)
            c1, w1 = time.process_time_ns(), time.monotonic()
            periods = sim.counts["steps"] - 1
            return {"periods": periods, "cpu_us": (c1 - c0) / 1e3, "wall_s": w1 - w0,
                    "overruns": sim.counts["realtime_overruns"],
                    "answered": sum(int(n.counts["torques"]) for n in nodes
                                    if isinstance(n, controller.ControllerNode)) / 2}
        finally:
            for node in reversed(nodes):
                node.destroy_node()
            rclpy.try_shutdown(context=ctx)
            for obj, meth, f in reversed(saved):
                setattr(obj, meth, f)

    with tempfile.TemporaryDirectory(prefix="eaob_budget_") as work:
        say(f"one message hop, {hops} messages")
        hop = _hop_cost(hops)
        say(f"graph in one process, plain, {seconds:g} s")
        plain = run(False, work + "/plain")
        say(f"graph in one process, timed, {seconds:g} s")
        timed_run = run(True, work + "/timed")
    per = timed_run["periods"]
    comps: dict[str, dict] = {}
    pubs: dict[str, dict] = {}
    for name, (ns, calls) in acc.items():
        row = {"us_per_period": ns / 1e3 / per, "calls_per_period": calls / per,
               "us_per_call": ns / 1e3 / max(calls, 1)}
        (pubs if name.startswith("publish ") else comps)[name] = row
    timed_us = sum(r["us_per_period"] for r in (*comps.values(), *pubs.values()))
    total = timed_run["cpu_us"] / per
    comps["publish (rclpy conversion, CDR, DDS write), all topics"] = {
        "us_per_period": sum(r["us_per_period"] for r in pubs.values()),
        "calls_per_period": sum(r["calls_per_period"] for r in pubs.values()),
        "us_per_call": sum(r["us_per_period"] for r in pubs.values())
        / max(sum(r["calls_per_period"] for r in pubs.values()), 1e-9)}
    callbacks = sum(r["calls_per_period"] for k, r in comps.items()
                    if not k.startswith(("publish", "observer step", "control law", "bag write", "plant")))
    comps["executor + DDS delivery (take, deserialize, dispatch, DDS threads)"] = {
        "us_per_period": total - timed_us, "calls_per_period": callbacks,
        "us_per_call": (total - timed_us) / max(callbacks, 1e-9)}
    return {
        "scenario": scenario, "seconds": seconds, "period_us": cfg.dt * 1e6, "cpus": os.cpu_count(),
        "cpu_us_per_period": plain["cpu_us"] / max(plain["periods"], 1),
        "cpu_us_per_period_timed": total,
        "periods": plain["periods"], "wall_s": plain["wall_s"], "overruns": plain["overruns"],
        "answered_per_period": plain["answered"] / max(plain["periods"], 1),
        "components": dict(sorted(comps.items(), key=lambda kv: -kv[1]["us_per_period"])),
        "publish_by_topic": dict(sorted(pubs.items(), key=lambda kv: -kv[1]["us_per_period"])),
        **hop,
    }
