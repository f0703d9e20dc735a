"""``eaob-bench [observer|scenario|graph|all] [--json FILE]``: the DESIGN "Performance" figures."""

from __future__ import annotations

import argparse
import json
import sys

from .. import bench

_NOT_YET: dict[str, str] = {}


def _print_graph(r: dict) -> None:
    print(f"graph ({r['config']}, {len(r['cpu_percent'])} processes, {r['scenario']}, "
          f"{r['seconds']:g} s realtime at 1 kHz, {r['cpus']} CPUs):")
    for side, v in r["latency_us"].items():
        print(f"  latency {side:6s} p50 {v['p50']:8.0f} us  p99 {v['p99']:8.0f} us  "
              f"max {r['latency_max_us'][side]:8.0f} us   (target p99 <= 500, composed)")
    print(f"  late periods (> 1.5 ms): {r['late_periods']} of {r['periods']} = "
          f"{100 * r['late_periods_fraction']:.3f} %   (target < 0.1 %)")
    lost = {t: n for t, n in r["recorded_lost_by_topic"].items() if n}
    print(f"  recorded lost: {r['recorded_lost']} of {sum(r['sent'].values())} counted messages"
          + (f" ({', '.join(f'{t} {n}' for t, n in lost.items())})" if lost else "") + "   (target 0)")
    print("  cpu % of a core: " + ", ".join(f"{k} {v:.0f}" for k, v in r["cpu_percent"].items())
          + f"  (sum {sum(r['cpu_percent'].values()):.0f})")
    print(f"  max |q| master {r['q_abs_max']['master']:.3g} rad, slave {r['q_abs_max']['slave']:.3g} rad "
          f"(stable in realtime: {r['stable']}"
          + (f"; phantom_sim stopped a diverged plant after {r['periods']} periods" if r["diverged"] else "")
          + ")")
    bad = {k: v for k, v in r["exit_codes"].items() if v}
    if bad:
        print(f"  processes that did not exit cleanly: {bad}; see {r['log']}")


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(
        prog="eaob-bench",
        description="Measure observer step time (and, once built, scenario and graph figures).",
    )
    parser.add_argument("which", nargs="?", default="all", choices=["observer", "scenario", "graph", "all"])
    parser.add_argument("--json", metavar="FILE", help="also write the figures as JSON")
    parser.add_argument("--steps", type=int, default=4000, help="observer: steps per round")
    parser.add_argument("--rounds", type=int, default=3, help="observer: interleaved rounds")
    parser.add_argument("--scenario", default="phantom_3dof_delayed", help="scenario: the bilateral file")
    parser.add_argument("--sim-s", type=float, default=4.0, help="scenario: simulated seconds")
    parser.add_argument("--profile", action="store_true", help="scenario: print a cProfile top 15")
    parser.add_argument("--seconds", type=float, default=10.0, help="graph: realtime seconds at 1/dt")
    parser.add_argument("--graph-scenario", default="thesis_5_4_3",
                        help="graph: a bilateral scenario stable in realtime")
    parser.add_argument("--domain-id", type=int, default=None,
                        help="graph: ROS_DOMAIN_ID of the benchmarked graph (default: the environment's)")
    parser.add_argument("--keep", metavar="DIR", help="graph: keep the bag and the nodes' log in DIR/CONFIG")
    parser.add_argument("--config", choices=["separate", "composed", "both"], default="both",
                        help="graph: one process per node, composed sites (one `site` process per "
                             "side), or both one after the other (default)")
    args = parser.parse_args(argv)

    result: dict = {}
    wanted = ["observer", "scenario", "graph"] if args.which == "all" else [args.which]
    for name in wanted:
        if name in _NOT_YET:
            print(f"eaob-bench {name}: not available yet: needs {_NOT_YET[name]}", file=sys.stderr)
            if args.which != "all":
                return 2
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
        if name == "scenario":
            r = bench.bench_scenario(args.scenario, args.sim_s, profile=args.profile)
            prof = r.pop("profile", None)
            result["scenario"] = r
            print(f"scenario ({r['name']}, {r['sim_s']:g} simulated s, one process): "
                  f"{r['wall_s_per_sim_s']:.3f} wall s per simulated s ({r['us_per_step']:.0f} us/step; "
                  f"target <= 0.1)")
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
