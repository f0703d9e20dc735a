"""``eaob-replay play BAG``: republish a recorded session with its original timing.

DESIGN "Command lines": ``eaob-replay play BAG [--rate R] [--loop] [--clock] [--topics T ...]
[--start S]``, plus ``--exclude``, ``--remap``, ``--loop-count``, ``--clock-hz``, ``--delay`` and
``--ros-args``. The work is :func:`eaob_teleop.nodes.player.play_bag`; rclpy is imported only
when the command runs, so ``eaob-replay estimate`` / ``repair`` (and ``--help``) never load it.

Exit codes (those of the dispatcher, :mod:`eaob_teleop.cli.replay`): 0 played to the end,
1 nothing could be published (every selected topic's type missing here, or no message after
--start), 2 bad bag or options (one line on stderr), 130 stopped by Ctrl-C / SIGTERM (the report
of what was sent is still printed).
"""

from __future__ import annotations

import argparse
import sys

from ..replay.playback import PlayOptions, parse_remap, topic_list

__all__ = ["add_parser", "run"]

_DESCRIPTION = """\
Republish every message of a bag (rosbag2 MCAP: a bags/<session>/ directory, with or without
metadata.yaml, or the .mcap file) on its recorded topics, with the recorded timing (log-time
differences divided by --rate) and each topic's recorded QoS (reliability, durability, history
and depth). Messages go out as the recorded CDR bytes. Topics whose message type is not
installed here are skipped with a warning. At the end a report gives the messages published
per topic, the wall time and how late the player was (max and mean)."""

_EPILOG = """\
examples:
  eaob-replay play bags/sample                          # everything, real time
  eaob-replay play bags/sample --rate 10 --topics /master/joint_states /slave/estimate
  eaob-replay play bags/sample --clock --exclude /diagnostics    # use_sim_time nodes follow it
  eaob-replay play run.mcap --start 2.5 --remap /master/joint_states:=/js --loop
  eaob-replay play bags/sample --ros-args --log-level warn

exit codes: 0 done, 1 nothing published, 2 bag or option error,
            130 interrupted (Ctrl-C / SIGTERM)."""


def _finite_number(text: str, *, strict: bool) -> float:
    """A finite float > 0 (``strict``) or >= 0, else an ArgumentTypeError naming the text."""
    try:
        value = float(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected a number, got {text!r}") from None
    if not (value > 0 if strict else value >= 0) or value == float("inf"):
        raise argparse.ArgumentTypeError(
            f"must be a finite number {'>' if strict else '>='} 0, got {text!r}")
    return value


def _positive(text: str) -> float:
    return _finite_number(text, strict=True)


def _non_negative(text: str) -> float:
    return _finite_number(text, strict=False)


def _count(text: str) -> int:
    try:
        value = int(text)
    except ValueError:
        raise argparse.ArgumentTypeError(f"expected an integer, got {text!r}") from None
    if value < 1:
        raise argparse.ArgumentTypeError(f"must be >= 1, got {text!r}")
    return value


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``play`` sub-parser (its options and help) to the dispatcher's subparsers."""
    p = subparsers.add_parser(
        "play", help="republish a bag with its original timing and QoS",
        description=_DESCRIPTION, epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bag", metavar="BAG", help="bag directory (bags/<session>/) or .mcap file")
    p.add_argument("--rate", type=_positive, default=1.0, metavar="R",
                   help="speed factor, > 0 (2 = twice as fast; default 1)")
    p.add_argument("--loop", action="store_true",
                   help="start over at the end, until Ctrl-C (or --loop-count passes)")
    p.add_argument("--loop-count", type=_count, default=None, metavar="N",
                   help="play the bag N times (implies --loop)")
    p.add_argument("--clock", action="store_true",
                   help="publish rosgraph_msgs/Clock on /clock from bag time (for nodes with "
                        "use_sim_time); the bag's own /clock topic is then not republished")
    p.add_argument("--clock-hz", type=_positive, default=100.0, metavar="HZ",
                   help="/clock frequency in wall-clock Hz (default 100; with --clock)")
    p.add_argument("--topics", nargs="+", action="append", metavar="T",
                   help="play only these topics (names as recorded)")
    p.add_argument("--exclude", nargs="+", action="append", metavar="T",
                   help="never play these topics")
    p.add_argument("--start", type=_non_negative, default=0.0, metavar="S",
                   help="start S seconds after the bag's first message (default 0)")
    p.add_argument("--remap", action="append", default=[], metavar="FROM:=TO",
                   help="publish the bag topic FROM as TO (repeatable)")
    p.add_argument("--delay", type=_non_negative, default=0.5, metavar="D",
                   help="wait D seconds after creating the publishers, so subscribers can "
                        "match before the first message (default 0.5)")
    p.add_argument("--ros-args", nargs=argparse.REMAINDER, default=None, dest="ros_args",
                   metavar="ARGS", help="the rest goes to ROS (e.g. -r __node:=player, "
                                        "--log-level warn); must come last")
    return p


def run(args: argparse.Namespace) -> int:
    """Play ``args.bag``; print the report on stdout. Returns 0, 1 when nothing was published,
    or 130 when interrupted.

    Raises:
        BagError, ConfigError: turned into one line + exit 2 by the dispatcher.
    """
    loops = args.loop_count if args.loop_count is not None else (0 if args.loop else 1)
    options = PlayOptions(
        rate=args.rate, loops=loops, clock_hz=args.clock_hz if args.clock else None,
        topics=topic_list(args.topics), exclude=topic_list(args.exclude) or (),
        start_s=args.start, remaps=tuple(parse_remap(r) for r in args.remap),
        delay_s=args.delay)
    from ..nodes.player import play_bag  # rclpy only when playing

    report = play_bag(args.bag, options, ros_args=args.ros_args)
    print(report.format(), flush=True)
    if report.interrupted:
        print("eaob-replay play: interrupted", file=sys.stderr)
        return 130
    if report.total == 0:
        print("eaob-replay play: nothing was published (see the report)", file=sys.stderr)
        return 1
    return 0
