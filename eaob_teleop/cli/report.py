"""``eaob-report``: metrics.json and figures of a recorded session.

    eaob-report BAG --out DIR [--params FILE] [--set key=value ...] [--no-plots]

DIR/metrics.json has DESIGN's keys (``tracking`` per (5.15), ``intervals.contact``,
``estimators.<side>_<name>.force_rmse`` of the RECORDED estimates vs the recorded truth,
``stable``, ``duration_s``, ``dt``) plus ``channel`` from the recorded packets and /relay/stats;
the figures are position.png, forces.png, delays.png, channel.png and <side>_params.png. The core
is :mod:`eaob_teleop.replay.report` (the offline runner's metric and plot functions on the recorded
samples). The scenario (truth parameters, environment for the contact test, model for fk) is the
bag's scenario.yaml, else ``--params`` (a scenario file) with ``--set`` overrides, else none
(joint-space positions, contact where T_e truth != 0).
Exit: 0, 1 when the session is not ``stable``, 2 on a bag or configuration error (one line).
"""

from __future__ import annotations

import argparse
import json
import sys
from pathlib import Path

from . import guarded

__all__ = ["main", "build_parser"]


def build_parser() -> argparse.ArgumentParser:
    p = argparse.ArgumentParser(
        prog="eaob-report",
        description="Metrics (tracking (5.15), force RMSE of the recorded estimates, channel) "
                    "and plots of a recorded bilateral session.")
    p.add_argument("bag", metavar="BAG", type=Path, help="bag directory (or its .mcap)")
    p.add_argument("--out", metavar="DIR", type=Path, required=True, help="output directory")
    p.add_argument("--params", metavar="FILE", type=Path, default=None,
                   help="the session's scenario file when the bag has no scenario.yaml")
    p.add_argument("--set", metavar="key=value", action="append", default=[], dest="overrides",
                   help="override of the --params scenario (as eaob-scenario --set), repeatable")
    p.add_argument("--no-plots", action="store_true", help="skip the PNG figures")
    return p


def _fmt(v) -> str:
    return "-" if v is None else "[" + ", ".join("-" if x is None else f"{x:.4g}" for x in v) + "]"


def run(args) -> int:
    from ..replay.report import plot_report, report_metrics
    from ..replay.session import load_session, resolve_scenario

    session = load_session(args.bag)
    cfg, source = resolve_scenario(session, args.params, args.overrides)
    m, res = report_metrics(session, cfg)
    m["scenario_source"] = source or None
    args.out.mkdir(parents=True, exist_ok=True)
    path = args.out / "metrics.json"
    path.write_text(json.dumps(m, indent=2, allow_nan=False) + "\n", encoding="utf-8")
    plots = [] if args.no_plots else plot_report(res, args.out)
    tr = m["tracking"]
    print(f"session {args.bag} ({m['scenario']}, {m['samples']} samples, {m['duration_s']:g} s): "
          f"stable {m['stable']}, contacts {len(m['intervals']['contact'])}")
    print(f"tracking (5.15): position_rms_free {_fmt(tr['position_rms_free'])}, "
          f"torque_rms_contact {_fmt(tr['torque_rms_contact'])} N m")
    for name, e in m["estimators"].items():
        print(f"{name}: force_rmse {_fmt(e['force_rmse'])} N m")
    for direction, c in m["channel"].items():
        print(f"channel {direction}: sent {c['sent']}, delivered {c['delivered']}, dropped "
              f"{c['dropped']}, delay min/mean/max {_fmt([c.get('delay_min'), c.get('delay_mean'), c.get('delay_max')])} s")
    for note in m["notes"]:
        print(f"note: {note}")
    print(f"wrote {path}, {len(plots)} plots")
    return 0 if m["stable"] else 1


def main(argv: list[str] | None = None) -> int:
    args = build_parser().parse_args(argv)
    return guarded("eaob-report", lambda: run(args))

if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
