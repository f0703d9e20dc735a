"""``eaob-replay``: play a recorded session, re-estimate it offline, or repair a killed bag.

    eaob-replay play BAG [--rate R] [--loop] [--clock] [--topics T ...] [--exclude T ...]
                         [--start S] [--remap FROM:=TO ...]
    eaob-replay estimate BAG --side master|slave [--params FILE] [--set key=value ...]
                             [--sweep key=v1,v2,...] --out DIR
    eaob-replay repair BAG

Each subcommand lives in its own module (``_replay_play``, ``_replay_estimate``,
``_replay_repair``), which provides ``add_parser(subparsers)`` and ``run(args) -> int``; this file
only dispatches and turns the errors a user can cause (a missing, truncated or corrupt bag, a bad
parameter file) into one clear line on stderr and exit code 2, never a traceback.
Exit codes: 0 success, 1 the command ran but its result is bad (e.g. an estimator diverged),
2 usage, configuration or bag error, 130 interrupted.
"""

from __future__ import annotations

import argparse
import importlib
import sys

from . import guarded

__all__ = ["main", "build_parser"]

_SUBCOMMANDS = ("play", "estimate", "repair")


def build_parser() -> argparse.ArgumentParser:
    parser = argparse.ArgumentParser(
        prog="eaob-replay",
        description="Replay and offline re-estimation of recorded sessions (rosbag2 MCAP bags).")
    sub = parser.add_subparsers(dest="command", metavar="{" + ",".join(_SUBCOMMANDS) + "}")
    sub.required = True
    for name in _SUBCOMMANDS:
        module = importlib.import_module(f"._replay_{name}", __package__)
        module.add_parser(sub)
    return parser


def main(argv: list[str] | None = None) -> int:
    parser = build_parser()
    args = parser.parse_args(argv)
    module = importlib.import_module(f"._replay_{args.command}", __package__)
    return guarded(f"eaob-replay {args.command}", lambda: module.run(args))

if __name__ == "__main__":  # pragma: no cover
    sys.exit(main())
