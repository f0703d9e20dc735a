"""``eaob-compare``: laws x observers x channels on one base scenario -> one table and plots.

    eaob-compare PLAN.yaml [--out DIR] [--jobs N] [--fresh] [--no-plots] [--progress auto|always|never]
    eaob-compare --base SCENARIO --law NAME=YAML [--law ...] [--observer NAME=k=v;k=v ...]
                 [--channel NAME=YAML ...] [--set key=value ...] [--seed N] [--duration S] ...

Every case runs the offline bilateral runner in a process pool (``--jobs``, default every core);
each finished case is written to DIR/cases/ at once, so a rerun after an interruption runs only
what is missing (``--fresh``: all again). Writes DIR/table.md, DIR/table.json, DIR/compare.png
and DIR/energy.png (default DIR: runs/compare/<plan name>/), and prints the table.
The plan format and the metrics: :mod:`eaob_teleop.cli._compare`.
Exit code: 0 every case ran (stable or not: the table says), 1 a case raised, 2 a configuration
error (one line), 130 interrupted (finished cases are kept).
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from . import guarded

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="eaob-compare",
        description="Compare bilateral laws x observers x channels on one base scenario "
                    "(stability, transparency, channel energy, force estimation).")
    p.add_argument("plan", nargs="?", metavar="PLAN.yaml", type=Path,
                   help="a plan file (config/compare/*.yaml); or give --base and --law")
    p.add_argument("--base", metavar="SCENARIO", help="the base scenario (instead of a plan)")
    p.add_argument("--law", metavar="NAME=YAML", action="append", default=[],
                   help="a law: NAME={type: tdpa, K: 0.8, P: 2} (repeatable)")
    p.add_argument("--observer", metavar="NAME=key=value;...", action="append", default=[],
                   help="an observer case as overrides of the estimators (repeatable)")
    p.add_argument("--channel", metavar="NAME=YAML", action="append", default=[],
                   help="a channel section (repeatable)")
    p.add_argument("--set", metavar="key=value", action="append", default=[], dest="overrides",
                   help="override a key of the base scenario (repeatable)")
    p.add_argument("--seed", type=int, default=None, help="the runs' seed (default the plan's)")
    p.add_argument("--duration", type=float, default=None, help="duration_s of every run")
    p.add_argument("--out", type=Path, default=None, metavar="DIR",
                   help="output directory (default runs/compare/<plan>)")
    p.add_argument("--jobs", type=int, default=None, metavar="N",
                   help="worker processes (default os.cpu_count())")
    p.add_argument("--fresh", action="store_true", help="rerun finished cases too")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    p.add_argument("--progress", choices=("auto", "always", "never"), default="auto",
                   help="progress bar on stderr (auto: on a terminal)")
    p.add_argument("--quiet", action="store_true", help="do not print the table")
    return p


def _run(args) -> int:
    from ..errors import ConfigError
    from ._compare import load_plan, markdown_table, plan_from_flags, run_plan, write_outputs

    if args.plan is not None:
        if args.base or args.law:
            raise ConfigError("--base", "give a plan file or --base/--law, not both",
                              has_value=False)
        plan = load_plan(args.plan)
        if args.overrides or args.seed is not None or args.duration is not None:
            from ..scenario import load_yaml

            doc = load_yaml(args.plan)
            doc["set"] = list(doc.get("set") or []) + list(args.overrides)
            if args.seed is not None:
                doc["seed"] = args.seed
            if args.duration is not None:
                doc["duration_s"] = args.duration
            from ._compare import build_plan

            plan = build_plan(doc, Path(args.plan).parent)
        name = Path(args.plan).stem
    else:
        if not args.base or not args.law:
            raise ConfigError("--law", "give a plan file, or --base and at least one --law",
                              has_value=False)
        plan = plan_from_flags(args.base, args.law, args.observer, args.channel, args.overrides,
                               args.seed, args.duration)
        name = Path(args.base).stem
    out = args.out if args.out is not None else Path("runs") / "compare" / name
    progress = {"auto": True, "always": "force", "never": False}[args.progress]
    log = None if args.quiet else (lambda s: print(f"eaob-compare: {s}", file=sys.stderr))
    if log:
        log(f"{len(plan.cases)} cases on {plan.base}, out {out}")
    records, ran, errors = run_plan(plan, out, jobs=args.jobs, fresh=args.fresh,
                                    progress=progress, log=log)
    write_outputs(plan, records, out, plots=not args.no_plots)
    if not args.quiet:
        print(markdown_table(records), end="")
        print(f"{len(records)} of {len(plan.cases)} cases ({ran} run now); table: {out / 'table.md'}")
    for e in errors:
        print(f"eaob-compare: case failed: {e}", file=sys.stderr)
    return 1 if errors else 0


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return guarded("eaob-compare", lambda: _run(args))


if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
