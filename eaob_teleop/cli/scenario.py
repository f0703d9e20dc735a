"""``eaob-scenario``: run an offline scenario, or list the scenario files.

    eaob-scenario run NAME|FILE [--out DIR] [--set key=value ...] [--no-plots] [--no-bag] [--seed N]
    eaob-scenario list

``run`` writes DIR/metrics.json, DIR/timeseries.npz, DIR/scenario.yaml (the resolved file),
DIR/run.mcap + DIR/metadata.yaml (the run as the node graph records it, unless --no-bag) and
DIR/*.png (default DIR: runs/<scenario>/), then prints a short metrics table.
Exit code: 0 on success, 1 if any closed loop was unstable, 2 on a configuration error (the
message names the key and value; no traceback).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import guarded

__all__ = ["main", "build_parser", "format_summary"]


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="eaob-scenario",
        description="Offline single-arm scenarios of the thesis (IEAOB-N vs baselines).",
    )
    sub = parser.add_subparsers(dest="command", metavar="{run,list}")
    sub.required = True
    run = sub.add_parser("run", help="run a scenario (name or YAML file)",
                         description="Run a scenario: one closed loop per estimator, same noise for all.")
    run.add_argument("scenario", metavar="NAME|FILE", help="scenario name (see `list`) or a YAML path")
    run.add_argument("--out", metavar="DIR", type=Path, default=None,
                     help="output directory (default runs/<scenario>/)")
    run.add_argument("--set", metavar="key=value", action="append", default=[], dest="overrides",
                     help="override a dotted key with a YAML value, e.g. --set duration_s=5 "
                          "--set estimators.ieaob1.R=[1e-4,1e-4] (repeatable)")
    run.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    run.add_argument("--no-bag", action="store_true",
                     help="skip DIR/run.mcap + DIR/metadata.yaml (the run as the node graph records "
                          "it; ~1 s per simulated second of a bilateral run)")
    run.add_argument("--seed", type=int, default=None, help="noise seed (overrides the file's seed)")
    run.add_argument("--progress", choices=("auto", "always", "never"), default="auto",
                     help="progress bar on stderr: auto = only on a terminal (default)")
    run.add_argument("--quiet", action="store_true", help="do not print the summary table")
    sub.add_parser("list", help="list the scenario files with a one-line description",
                   description="List scenario names (config/scenarios/*.yaml) and descriptions.")
    return parser


def _fmt_vec(v, fmt: str = "{:.3g}") -> str:
    if v is None:
        return "-"
    return "[" + ", ".join("-" if x is None else fmt.format(x) for x in v) + "]"


def format_summary(metrics: dict) -> str:
    """A short plain-text table of a metrics.json dict."""
    rows = [("estimator", "stable", "force_rmse", "te_rmse_contact", "max|theta err|", "pos_rms_free")]
    for name, m in metrics["estimators"].items():
        th = m.get("theta_error_final")
        th_txt = "-" if not th else f"{max(abs(x) for x in th if x is not None):.3g}"
        rows.append((name, "yes" if m.get("stable") else f"NO ({m.get('t_end_s', 0):.2f} s)",
                     _fmt_vec(m.get("force_rmse")), _fmt_vec(m.get("te_rmse_contact")), th_txt,
                     _fmt_vec(m.get("tracking", {}).get("position_rms_free"))))
    widths = [max(len(r[i]) for r in rows) for i in range(len(rows[0]))]
    lines = [f"scenario {metrics['scenario']}: {metrics['duration_s']:g} s at dt = {metrics['dt']:g} s, "
             f"contacts {len(metrics['intervals']['contact'])}, stable {metrics['stable']}"]
    for j, r in enumerate(rows):
        lines.append("  ".join(c.ljust(w) for c, w in zip(r, widths)))
        if j == 0:
            lines.append("  ".join("-" * w for w in widths))
    if metrics.get("type") == "bilateral":
        tr = metrics["tracking"]
        lines.append(f"tracking (5.15): position_rms_free {_fmt_vec(tr.get('position_rms_free'))} m, "
                     f"torque_rms_contact {_fmt_vec(tr.get('torque_rms_contact'))} N m")
        for direction, c in (metrics.get("channel") or {}).items():
            lines.append(f"channel {direction}: sent {c['sent']}, delivered {c['delivered']}, "
                         f"dropped {c['dropped']}, delay min/mean/max "
                         f"{_fmt_vec([c['delay_min'], c['delay_mean'], c['delay_max']])} s")
        if metrics.get("failure"):
            lines.append(f"stopped: {metrics['failure']}")
    return "\n".join(lines)


def _cmd_list() -> int:
    from ..scenario import list_scenarios

    items = list_scenarios()
    if not items:
        print("no scenario files found", file=sys.stderr)
        return 1
    width = max(len(n) for n, _, _ in items)
    for name, desc, _ in items:
        print(f"{name.ljust(width)}  {desc}")
    return 0


def _cmd_run(args) -> int:
    from ..scenario import load_scenario
    from ..run import run_scenario, write_outputs

    overrides = list(args.overrides)
    if args.seed is not None:
        overrides.append(f"seed={args.seed}")
    cfg = load_scenario(args.scenario, overrides)
    progress = {"auto": True, "always": "force", "never": False}[args.progress]
    if cfg.data.get("type") == "bilateral":
        from ..run.bilateral import run_bilateral

        result = run_bilateral(cfg, progress=progress)
    else:
        result = run_scenario(cfg, progress=progress)
    out = args.out if args.out is not None else Path("runs") / cfg.name
    paths = write_outputs(result, out, plots=not args.no_plots, bag=not args.no_bag)
    if not args.quiet:
        print(format_summary(result.metrics))
        from .. import native

        print(native.summary(result.metrics["native"]))
        bag = f"{paths['bag'].name}, " if paths.get("bag") else ""
        print(f"wrote {paths['metrics']}, {paths['timeseries'].name}, {bag}{len(paths['plots'])} plots "
              f"({result.wall_time_s:.1f} s)")
    if getattr(result, "failure", ""):
        print(f"eaob-scenario: unstable at t = {result.t_end_s:.3f} s: {result.failure}", file=sys.stderr)
        return 1
    for name, lp in result.loops.items():
        if not lp.stable:
            print(f"eaob-scenario: {name}: unstable at t = {lp.t_end_s:.3f} s: {lp.failure}", file=sys.stderr)
    return 0 if result.stable else 1


def _one_line(fn):
    """``fn()``; a ConfigError whose text spans lines (a library's message passed on) is raised
    again with its whitespace collapsed, so that :func:`guarded` prints ONE line."""
    from ..errors import ConfigError

    try:
        return fn()
    except ConfigError as exc:
        text = str(exc)
        if len(text.splitlines()) > 1:
            exc.args = (" ".join(text.split()),)
        raise


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    return guarded("eaob-scenario", lambda: _one_line(
        lambda: _cmd_list() if args.command == "list" else _cmd_run(args)))

if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
