"""``eaob-replay estimate``: re-run one side's estimator over a recorded session.

    eaob-replay estimate BAG --side master|slave [--params FILE] [--set key=value ...]
                         [--sweep KEY=V1,V2,... ...] [--max-gap S] [--no-plots] --out DIR

Writes DIR/metrics.json (DESIGN keys; ``estimators.<side>_<name>`` with ``force_rmse``,
``theta_error_final``, ``recorded_force_rmse``, ``max_abs_difference_vs_recorded``), DIR/estimates/
(a bag: ``/<side>/estimate``, eaob_teleop_msgs/msg/Estimate), DIR/<side>_te.png and
DIR/<side>_params.png; with ``--sweep`` also DIR/sweep.json and a table on stdout.
The core is :mod:`eaob_teleop.replay.estimate`; this module only parses and prints.
Exit: 0, 1 when the replayed estimator diverged (or a sweep row did), 2 on a bag or
configuration error (one line on stderr, mapped by :mod:`eaob_teleop.cli.replay`).
"""

from __future__ import annotations

import argparse
import json
from pathlib import Path

__all__ = ["add_parser", "run"]

_EPILOG = """\
which estimator: --params FILE is a scenario file (its estimators.<side> entry) or an observer
parameter file (config/nodes/observer_*.yaml: its scenario + scenario_overrides + explicit
Q/R/x0/P0, or the explicit parameters alone, exactly as the observer node builds it); without
--params, the bag's scenario.yaml (written by scripts/run_all.sh). --set applies dotted scenario
keys as eaob-scenario --set (list entries by index: estimators.slave.Q.16=100); with an observer
parameter file it sets node parameters (--set Q=[...]).

--sweep KEY=V1,V2,... runs every value (several --sweep: every combination, a grid) as an extra
--set and prints values vs force RMSE per joint and stable. Values are separated by ',' or ';'
outside brackets, each parsed as YAML, so a list is one value:
  --sweep estimators.slave.Q.16=1,100,1000
  --sweep 'estimators.slave.R=[1e-4,1e-4];[1e-3,1e-3]'

the truth (force RMSE, theta error) is the bag's truth topics; theta_error_final needs the true
theta, from the bag's scenario.yaml (else the --params scenario file), null otherwise.
"""


def add_parser(subparsers) -> argparse.ArgumentParser:
    p = subparsers.add_parser(
        "estimate", help="re-run an estimator over a recorded session, metrics against truth",
        description="Run one side's estimator offline over the recorded measurements and "
                    "applied torques (joint_states), as the observer node does; metrics against "
                    "the recorded truth and against the recorded estimates.",
        epilog=_EPILOG, formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bag", metavar="BAG", type=Path, help="bag directory (or its .mcap)")
    p.add_argument("--side", required=True, help="master | slave")
    p.add_argument("--params", metavar="FILE", type=Path, default=None,
                   help="scenario file or observer parameter file (default: BAG/scenario.yaml)")
    p.add_argument("--set", metavar="key=value", action="append", default=[], dest="overrides",
                   help="override (repeatable), e.g. --set estimators.slave.R=[1e-3,1e-3]")
    p.add_argument("--sweep", metavar="KEY=V1,V2,...", action="append", default=[],
                   help="values to sweep (repeatable: a grid), see below")
    p.add_argument("--max-gap", metavar="S", type=float, default=0.1,
                   help="the observer's max_gap_s: a larger stamp gap restarts the filter (0.1)")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.add_argument("--out", metavar="DIR", type=Path, required=True, help="output directory")
    return p


def _fmt(v) -> str:
    return "-" if v is None else "[" + ", ".join("-" if x is None else f"{x:.4g}" for x in v) + "]"


def run(args) -> int:
    from ..replay.estimate import (estimate_session, format_sweep, plot_estimate, run_sweep,
                                side_contact, write_estimates_bag)
    from ..replay.session import load_session, resolve_estimator, resolve_scenario
    from ..errors import ConfigError
    from ..run.metrics import json_safe

    if args.side not in ("master", "slave"):
        raise ConfigError("--side", "expected master or slave", args.side)
    session = load_session(args.bag, sides=tuple({args.side, "slave"}),
                           slots=("joint_states", "truth", "estimate"), relay=False)
    session.require(args.side, "joint_states")
    session.require(args.side, "truth")
    truth_cfg, truth_src = resolve_scenario(session, args.params, args.overrides)
    setup = resolve_estimator(session, args.side, args.params, args.overrides)
    dt = (setup.scenario or truth_cfg).dt if (setup.scenario or truth_cfg) else session.sample_dt()
    contact = side_contact(session, args.side, truth_cfg)
    entry, rr = estimate_session(session, args.side, setup, truth_cfg, dt,
                                 max_gap_s=args.max_gap, contact=contact)
    out = args.out
    out.mkdir(parents=True, exist_ok=True)
    js = session.sides[args.side].joint_states["stamp_ns"]
    metrics = json_safe({
        "scenario": truth_cfg.name if truth_cfg is not None else (setup.scenario.name if setup.scenario else None),
        "bag": str(args.bag), "side": args.side, "command": "eaob-replay estimate",
        "duration_s": float((js[-1] - js[0]) * 1e-9) if js.size else 0.0, "dt": dt,
        "estimators": {setup.name: entry},
        "intervals": {"contact": entry.get("contact_intervals", [])},
        "stable": bool(rr.stable),
        "truth_source": truth_src or None, "estimator_source": setup.source,
        "overrides": list(args.overrides), "notes": session.notes,
    })
    code = 0 if rr.stable else 1
    if args.sweep:
        sw = run_sweep(session, args.side, args.sweep, params=args.params,
                       overrides=args.overrides, truth_cfg=truth_cfg, dt=dt, max_gap_s=args.max_gap)
        (out / "sweep.json").write_text(json.dumps(json_safe(sw), indent=2, allow_nan=False) + "\n",
                                        encoding="utf-8")
        print(format_sweep(sw))
        metrics["sweep"] = {"keys": sw["keys"], "rows": len(sw["rows"])}
        if not all(r["stable"] for r in sw["rows"]):
            code = 1
    (out / "metrics.json").write_text(json.dumps(metrics, indent=2, allow_nan=False) + "\n",
                                      encoding="utf-8")
    write_estimates_bag(out / "estimates", rr, args.side)
    plots = [] if args.no_plots else plot_estimate(session, args.side, rr, truth_cfg, out, contact[0])
    print(f"{setup.name} over {args.bag} ({len(rr.estimates)} samples, {setup.source}): "
          f"force_rmse {_fmt(entry['force_rmse'])} N m (recorded {_fmt(entry['recorded_force_rmse'])}), "
          f"max |new - recorded| {entry['max_abs_difference_vs_recorded']}, "
          f"stable {'yes' if rr.stable else 'NO: ' + rr.failure}")
    print(f"wrote {out / 'metrics.json'}, {out / 'estimates'}/, {len(plots)} plots"
          + (", sweep.json" if args.sweep else ""))
    return code
