"""``eaob-replay repair BAG``: make a killed recorder's bag readable again.

The work is :func:`eaob_teleop.bag.repair`: every message of every complete chunk whose CRC
checks is kept (in order, with its times, sequence number, schema, QoS and type hash), the MCAP
is rewritten with a valid summary and metadata.yaml is written with the recovered counts. A bag
that is already complete is left alone (its metadata.yaml is regenerated if missing or not
valid). Other files in the bag directory (scenario.yaml, README.md) are not touched.

Exit codes (those of the dispatcher, :mod:`eaob_teleop.cli.replay`): 0 the bag is complete (it
was, or it is now, with everything up to the last complete chunk); 1 it was repaired but damaged
chunks in the middle had to be dropped, or no message at all could be recovered (killed before
its first chunk was complete; the bag is then valid and empty); a warning line on stderr says
which; 2 not a bag (missing path, an empty file or one that is not MCAP, an unreadable
metadata.yaml with no MCAP next to it, a directory that cannot be written): one line on stderr.
"""

from __future__ import annotations

import argparse
import sys

__all__ = ["add_parser", "run", "exit_code"]

_DESCRIPTION = """\
Repair a bag whose recorder was killed (SIGKILL, power loss, full disk): the MCAP file has no
summary and metadata.yaml is missing or stale. Every message up to the last complete chunk is
kept (chunks whose CRC does not check are dropped), the file is rewritten with a summary, and
metadata.yaml is written with the recovered counts. Prints the report: messages kept per topic,
chunks recovered / skipped, bytes dropped."""

_EPILOG = """\
examples:
  eaob-replay repair bags/session_20261212_101500
  eaob-replay repair bags/session_20261212_101500/session_20261212_101500_0.mcap --keep-original

exit codes: 0 complete (was, or now is), 1 repaired with damaged chunks dropped or nothing
            recovered, 2 not a bag (missing, not MCAP, empty, unreadable metadata)."""


def add_parser(subparsers: argparse._SubParsersAction) -> argparse.ArgumentParser:
    """Add the ``repair`` sub-parser to the dispatcher's subparsers."""
    p = subparsers.add_parser(
        "repair", help="restore a killed recorder's bag (summary and metadata.yaml)",
        description=_DESCRIPTION, epilog=_EPILOG,
        formatter_class=argparse.RawDescriptionHelpFormatter)
    p.add_argument("bag", metavar="BAG", help="bag directory (bags/<session>/) or its .mcap file")
    p.add_argument("--keep-original", action="store_true",
                   help="keep the damaged file as <name>.mcap.damaged next to the repaired one")
    return p


def exit_code(report) -> tuple[int, str]:
    """The command's exit code for a :class:`~eaob_teleop.bag.RepairReport`, and the warning
    line for stderr ("" when the code is 0)."""
    if report.recovered_messages == 0:
        return 1, (f"{report.mcap_path}: no complete chunk; nothing recovered "
                   f"({report.bytes_discarded} of {report.bytes_total} bytes dropped)")
    if report.chunks_skipped:
        return 1, (f"{report.mcap_path}: {report.chunks_skipped} damaged chunks dropped "
                   f"(CRC or payload), {report.recovered_messages} messages kept")
    return 0, ""


def run(args: argparse.Namespace) -> int:
    """Repair ``args.bag``; print the report. BagError propagates (the dispatcher: exit 2)."""
    from ..bag import BagError, repair

    try:
        report = repair(args.bag, keep_original=bool(args.keep_original))
    except OSError as exc:   # e.g. a read-only bag directory: the rename or the rewrite fails
        raise BagError(f"{exc.filename or args.bag}: cannot repair ({exc.strerror or exc})") from None
    print(report)
    code, warning = exit_code(report)
    if warning:
        print(f"eaob-replay repair: {warning}", file=sys.stderr)
    return code
