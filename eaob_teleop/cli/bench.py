"""``eaob-bench [observer|scenario|graph|budget|lockstep|all] [--json FILE]``: the DESIGN
"Performance" figures (``all`` = observer, scenario, graph); ``budget``: the graph's CPU per
control period by component, every node in one process (:func:`eaob_teleop.bench.bench_graph_budget`);
``lockstep``: the lockstep graph's steps per second, CPU per step per process and (``--check-equal``)
its bag against the offline runner, bit for bit (:mod:`eaob_teleop.bench.lockstep`). Prints each
result (and the path that ran: kernel, baseline, configuration) and writes them as JSON."""

from __future__ import annotations

import argparse
import json
import os
import sys

import numpy as np

from .. import bench


def _print_rates(r: dict) -> None:
    print(f"graph rates ({r['scenario']}, {r['seconds']:g} s per run; targets per period: realtime "
          f"factor >= {r['targets']['realtime_factor_min']}, p99 <= "
          f"{r['targets']['latency_p99_periods_max']:g} period, late < "
          f"{100 * r['targets']['late_periods_fraction_max']:g} %, 0 lost, stable); load "
          f"{os.getloadavg()[0]:.2f}")
    for c, by in r["by_config"].items():
        held = by["highest_rate_held"]
        print(f"  {c}: highest rate held {'none' if held is None else f'{held:g} Hz'}")
        for key, v in by["runs"].items():
            lat = v["latency_us"]
            print(f"    {key:>6s} Hz: {'holds' if v['holds'] else 'misses'}; realtime factor "
                  f"{v['realtime_factor']:.3f}, p99 master/slave {lat['master']['p99']:.0f} / "
                  f"{lat['slave']['p99']:.0f} us, late {100 * v['late_periods_fraction']:.1f} %, lost "
                  f"{v['recorded_lost']}, stable {v['stable']}"
                  + (f" ({'; '.join(v['misses'])})" if v["misses"] else ""))


def _print_graph(r: dict) -> None:
    print(f"graph ({r['config']}, {len(r['cpu_percent'])} processes, {r['scenario']}, "
          f"{r['seconds']:g} s realtime at 1 kHz, {r['cpus']} CPUs):")
    for side, v in r["latency_us"].items():
        pr = r.get("latency_probe_us", {}).get(side)
        print(f"  latency {side:6s} p50 {v['p50']:8.0f} us  p99 {v['p99']:8.0f} us  "
              f"max {r['latency_max_us'][side]:8.0f} us at phantom_sim"
              + (f"; probe p50 {pr['p50']:.0f} p99 {pr['p99']:.0f} us" if pr else "")
              + "   (target p99 <= 500, composed)")
    print(f"  late periods (> 1.5 ms): {r['late_periods']} of {r['periods']} = "
          f"{100 * r['late_periods_fraction']:.3f} %   (target < 0.1 %)")
    lost = {t: n for t, n in r["recorded_lost_by_topic"].items() if n}
    print(f"  recorded lost: {r['recorded_lost']} of {sum(r['sent'].values())} counted messages"
          + (f" ({', '.join(f'{t} {n}' for t, n in lost.items())})" if lost else "") + "   (target 0)")
    print("  cpu % of a core: " + ", ".join(f"{k} {v:.0f}" for k, v in r["cpu_percent"].items())
          + f"  (sum {sum(r['cpu_percent'].values()):.0f})")
    if "cpu_us_per_period" in r:
        per = r["cpu_us_per_period"]
        print("  cpu us per simulated period: " + ", ".join(f"{k} {v:.0f}" for k, v in per.items())
              + f"  (sum {sum(per.values()):.0f}); simulation ran at {r['realtime_factor']:.2f} x realtime")
    print(f"  max |q| master {r['q_abs_max']['master']:.3g} rad, slave {r['q_abs_max']['slave']:.3g} rad "
          f"(stable in realtime: {r['stable']}"
          + (f"; phantom_sim stopped a diverged plant after {r['periods']} periods" if r["diverged"] else "")
          + ")")
    bad = {k: v for k, v in r["exit_codes"].items() if v}
    if bad:
        print(f"  processes that did not exit cleanly: {bad}; see {r['log']}")


def _print_budget(r: dict) -> None:
    print(f"graph CPU budget per {r['period_us']:.0f} us period ({r['scenario']}, every node in one "
          f"process, {r['periods']} periods in {r['wall_s']:.1f} s, {r['cpus']} CPUs):")
    print(f"  process CPU {r['cpu_us_per_period']:.0f} us per period ({r['cpu_us_per_period_timed']:.0f} "
          f"with the callbacks timed); {r['overruns']} late periods; "
          f"{r['answered_per_period']:.2f} of 1 samples per side answered")
    for name, v in r["components"].items():
        print(f"  {name:68s} {v['us_per_period']:7.1f} us/period  "
              f"({v['calls_per_period']:5.2f} x {v['us_per_call']:6.1f} us)")
    print("  publish by topic: " + ", ".join(f"{t.split(' ', 1)[1]} {v['us_per_call']:.0f}"
                                             for t, v in r["publish_by_topic"].items()) + " us/call")
    print(f"  one message hop in one process (EventsExecutor): {r['hop_us']:.1f} us, "
          f"raw subscription {r['hop_raw_us']:.1f} us")


def _fmt(v, spec: str) -> str:
    return "-" if v is None or (isinstance(v, float) and not np.isfinite(v)) else format(v, spec)


def _print_lockstep(r: dict) -> None:
    """One column per configuration; the CPU per process below."""
    cs = [c for c in r["configs"] if c in r]
    print(f"lockstep ({r['scenario']}, {r['steps']} steps; {r['cpus']} CPUs ({r['usable_cpus']} usable), "
          f"{r['cpu_model']}; compiled paths: {', '.join(f'{k} {v}' for k, v in r['native'].items())}; "
          f"commit {r['commit'] or '?'}; load {r['loadavg_1min_start']:.2f} -> {r['loadavg_1min_end']:.2f}):")
    rows = [("steps done", lambda v: f"{v['steps']} of {v['steps_wanted']}"),
            ("wall s (step 0 to last)", lambda v: _fmt(v["wall_s"], ".2f")),
            ("steps/s", lambda v: _fmt(v["steps_per_s"], ".1f")),
            ("realtime factor", lambda v: _fmt(v["realtime_factor"], ".3f")),
            ("phantom_sim's last progress line", lambda v: _fmt(v["sim_progress_steps_per_s"], ".0f")
             + (" steps/s" if v["sim_progress_steps_per_s"] is not None else "")),
            ("CPU % of a core, sum", lambda v: _fmt(sum(v["cpu_percent"].values()), ".0f")),
            ("CPU us per step, sum", lambda v: _fmt(v["cpu_us_per_step_sum"], ".0f")),
            ("lockstep timeouts", lambda v: str(v["lockstep_timeouts"])),
            ("relay tick timeouts", lambda v: str(v["relay_tick_timeouts"])),
            ("recorded missing", lambda v: str(sum(v["recorded_missing"].values()))),
            ("load 1 min start / end", lambda v: f"{v['loadavg_1min_start']:.2f} / {v['loadavg_1min_end']:.2f}"),
            ("startup s (to step 0)", lambda v: _fmt(v["startup_s"], ".1f"))]
    if all("bit_identical" in r[c] for c in cs):
        rows += [("equal to offline, bit for bit", lambda v: str(v["bit_identical"])),
                 ("max |graph - offline|", lambda v: _fmt(max(v["equal_max_abs_diff"].values()), ".3g"))]
    w = max(len(n) for n, _ in rows)
    cols = [max(12, len(c)) for c in cs]
    print("  " + " " * w + "  " + "  ".join(f"{c:>{n}s}" for c, n in zip(cs, cols)))
    for name, f in rows:
        print(f"  {name:{w}s}  " + "  ".join(f"{f(r[c]):>{n}s}" for c, n in zip(cs, cols)))
    print(f"  (target: >= {r[cs[0]]['target_steps_per_s']:g} steps/s with separate processes; reported, "
          "not asserted; timeouts must be 0)" if cs else "")
    for c in cs:
        v = r[c]
        print(f"  {c}: CPU per process, % of a core / us per step: "
              + ", ".join(f"{k} {_fmt(p, '.0f')} / {_fmt(v['cpu_us_per_step'][k], '.0f')}"
                          for k, p in v["cpu_percent"].items()))
        if "equal_max_abs_diff" in v and not v["bit_identical"]:
            bad = {t: d for t, d in v["equal_max_abs_diff"].items() if d != 0.0}
            print(f"  {c}: differs from the offline runner: "
                  + ", ".join(f"{t} {d:.3g}" for t, d in bad.items())
                  + ("" if all(v["equal_stamps"].values()) else "; stamps differ")
                  + ("" if all(g == o for g, o in v["equal_samples"].values()) else "; counts differ"))
        bad_exit = {k: e for k, e in v["exit_codes"].items() if e}
        if bad_exit:
            print(f"  {c}: processes that did not exit cleanly: {bad_exit}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="eaob-bench",
        description="Measure the observer's step time, the offline runner's speed and the node "
                    "graph's figures (DESIGN \"Performance\").",
    )
    parser.add_argument("which", nargs="?", default="all",
                        choices=["observer", "scenario", "graph", "budget", "lockstep", "all"],
                        help="all = observer, scenario and graph; budget: the graph's CPU per "
                             "control period by component, every node in one process "
                             "(--seconds, --graph-scenario); lockstep: the graph of "
                             "scripts/run_all.sh SCENARIO --lockstep [--composed sites|all] with "
                             "phantom_sim's max_steps = --steps, recorded to a temporary bag: per "
                             "--config (default separate) the steps done, the wall time from step "
                             "0 to the last step (receipt of /clock), steps per second and realtime "
                             "factor (simulated s per wall s), CPU per process (%% of a core and us "
                             "per step, from /proc), the 1-minute load at start and end, the CPU "
                             "model and count, the compiled paths, phantom_sim's lockstep and relay "
                             "tick timeouts (0 on a healthy run); --check-equal: the bag's torques, "
                             "estimates, states and encoder samples against the offline runner "
                             "(max |difference| per topic; 0.0 = bit for bit). Speed is reported, "
                             "never judged (options: --steps, --config, --graph-scenario, "
                             "--domain-id, --keep, --json, --check-equal)")
    parser.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    parser.add_argument("--steps", type=int, default=4000,
                        help="observer: steps per round; lockstep: steps phantom_sim takes (its max_steps)")
    parser.add_argument("--rounds", type=int, default=3, help="observer: interleaved rounds")
    parser.add_argument("--scenario", default="phantom_3dof_delayed", help="scenario: the bilateral file")
    parser.add_argument("--sim-s", type=float, default=4.0, help="scenario: simulated seconds")
    parser.add_argument("--profile", action="store_true", help="scenario: print a cProfile top 15")
    parser.add_argument("--repeats", type=int, default=3,
                        help="scenario: runs (median), each followed by a baseline run")
    parser.add_argument("--no-baseline", action="store_true",
                        help="scenario: skip the in-process baseline (reference numpy/Python paths)")
    parser.add_argument("--components", action="store_true",
                        help="scenario: one more instrumented run, us per step per component")
    parser.add_argument("--seconds", type=float, default=10.0, help="graph: realtime seconds at 1/dt")
    parser.add_argument("--graph-scenario", default="thesis_5_4_3",
                        help="graph, budget, lockstep: a bilateral scenario (graph: stable in realtime)")
    parser.add_argument("--domain-id", type=int, default=None,
                        help="graph, lockstep: ROS_DOMAIN_ID of the benchmarked graph (default: the environment's)")
    parser.add_argument("--keep", metavar="DIR",
                        help="graph, lockstep: keep the bag and the nodes' log in DIR/CONFIG")
    parser.add_argument("--check-equal", action="store_true",
                        help="lockstep: compare the recorded /SIDE/hw/torque, torque_cmd, estimate, truth "
                             "and hw/encoder with the offline runner on the same scenario and steps")
    parser.add_argument("--config", default=None, metavar="CONFIG",
                        help="graph, lockstep: separate (one process per node; the lockstep default), "
                             "composed (one `site` "
                             "process per side; run_all.sh --composed), all (every node in ONE "
                             "process on one EventsExecutor; run_all.sh --composed all), split "
                             "(phantom_sim + both sites in one process pinned to CPU 0, recorder + "
                             "relay in one pinned to CPU 1; run_all.sh --composed split), both "
                             "(separate then composed; the graph default), every (all four), or a "
                             "comma-separated list, run one after the other")
    parser.add_argument("--rates", metavar="HZ,...",
                        help="graph: run every --config at each of these control rates (the "
                             "scenario with dt = 1/rate; default config with --rates: composed) "
                             "and report per configuration the highest rate at which it holds "
                             "the realtime targets (realtime factor >= 0.99, p99 sensor-to-torque "
                             "<= one period per side, < 1 %% late periods, 0 recorded lost, stable)")
    args = parser.parse_args(argv)
    config_given = args.config is not None
    if not config_given:
        args.config = "separate" if args.which == "lockstep" else "both"
    try:
        bench.graph_configs(args.config)
    except ValueError as exc:
        parser.error(f"--config: {exc}")
    if args.check_equal and args.which != "lockstep":
        parser.error("--check-equal: only with `eaob-bench lockstep`")
    if args.which == "lockstep" and args.steps < 2:
        parser.error(f"--steps: {args.steps}: expected at least 2 with lockstep")
    rates = None
    if args.rates is not None:
        if args.which != "graph":
            parser.error("--rates: only with `eaob-bench graph`")
        try:
            rates = bench.parse_rates(args.rates)
        except ValueError as exc:
            parser.error(f"--rates: {exc}")
        if not config_given:
            args.config = "composed"

    result: dict = {}
    from .. import native

    print(native.summary())
    wanted = ["observer", "scenario", "graph"] if args.which == "all" else [args.which]
    for name in wanted:
        if name == "graph" and rates is not None:
            r = bench.bench_graph_rates(args.seconds, args.graph_scenario, rates, config=args.config,
                                        domain_id=args.domain_id, keep_dir=args.keep,
                                        log=lambda m: print(f"[graph] {m}", file=sys.stderr))
            result["graph_rates"] = r
            _print_rates(r)
            continue
        if name == "graph":
            r = bench.bench_graph(args.seconds, args.graph_scenario, config=args.config,
                                  domain_id=args.domain_id, keep_dir=args.keep,
                                  log=lambda m: print(f"[graph] {m}", file=sys.stderr))
            result["graph"] = r
            for c in bench.GRAPH_CONFIGS:
                if c in r:
                    _print_graph(r[c])
            continue
        if name == "lockstep":
            from ..bench.lockstep import bench_lockstep

            r = bench_lockstep(args.steps, args.graph_scenario, config=args.config, domain_id=args.domain_id,
                               keep_dir=args.keep, check_equal=args.check_equal,
                               log=lambda m: print(f"[lockstep] {m}", file=sys.stderr))
            result["lockstep"] = r
            _print_lockstep(r)
            continue
        if name == "budget":
            r = bench.bench_graph_budget(args.seconds, args.graph_scenario,
                                         log=lambda m: print(f"[budget] {m}", file=sys.stderr))
            result["budget"] = r
            _print_budget(r)
            continue
        if name == "scenario":
            r = bench.bench_scenario(args.scenario, args.sim_s, profile=args.profile,
                                     repeats=args.repeats, baseline=not args.no_baseline,
                                     components=args.components)
            prof = r.pop("profile", None)
            result["scenario"] = r
            print(f"scenario ({r['name']}, {r['sim_s']:g} simulated s, one process, median of "
                  f"{r['runs']}): {r['wall_s_per_sim_s']:.3f} wall s per simulated s "
                  f"({r['us_per_step']:.0f} us/step; target <= 0.1); load {r['loadavg_1min'][0]:.2f}")
            if "speedup_vs_baseline" in r:
                print(f"  baseline (reference paths, same process): {r['baseline_wall_s_per_sim_s']:.3f} "
                      f"wall s per simulated s; {r['speedup_vs_baseline']:.2f} x faster")
            for k, v in r.get("components_us_per_step", {}).items():
                print(f"  {k:20s} {v:7.1f} us/step")
            if prof:
                print(prof)
            continue
        r = bench.bench_observer(steps=args.steps, rounds=args.rounds)
        result["observer"] = r
        print(f"observer ({r['model']}, {r['states']} states, {r['steps']} steps, kernel {r['kernel']}):")
        print(f"  IEAOB-1 standard  {r['ieaob1_us']:8.1f} us/step (median)")
        print(f"  UD-IEAOB-1        {r['ud_ieaob1_us']:8.1f} us/step  ({r['ud_over_standard']:.2f} x standard)")
        print(f"  filterpy EKF      {r['filterpy_us']:8.1f} us/step  (standard is {r['speedup_vs_filterpy']:.2f} x faster)")
    if args.json:
        with open(args.json, "w", encoding="utf-8") as fh:
            json.dump(result, fh, indent=2)
        print(f"wrote {args.json}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
