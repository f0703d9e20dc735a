"""repair: restore a bag whose writer was killed (no summary, maybe no metadata.yaml).

The damaged MCAP is scanned record by record (:func:`~eaob_teleop.bag.reader.scan_mcap`): every
schema, channel and message of every complete chunk whose CRC checks is kept, the scan stops at
the first truncated record. The kept messages are rewritten, in their original order and with
their original times, sequence numbers, schemas, QoS and type hashes, to a fresh MCAP at the
same path (summary, statistics, rosbag2 record) and metadata.yaml is written with the recovered
counts. The damaged file is first renamed ``<name>.mcap.damaged`` (so an interrupted repair can be
run again) and removed at the end unless ``keep_original=True``.
"""

from __future__ import annotations

import os
from dataclasses import dataclass, field
from pathlib import Path

from . import metadata as md
from .errors import BagCorruptError, BagError, BagIncompleteError, BagMetadataError
from .reader import BagReader, find_mcap, scan_mcap
from .writer import DEFAULT_CHUNK_SIZE, BagWriter

__all__ = ["repair", "RepairReport"]


@dataclass
class RepairReport:
    """What :func:`repair` found and did."""

    bag_dir: Path
    mcap_path: Path
    was_complete: bool                 # the file already had a valid summary
    recovered_messages: int
    topics: dict[str, int]             # recovered messages per topic
    chunks_recovered: int = 0
    chunks_skipped: int = 0            # damaged chunks (bad CRC / payload) dropped
    bytes_total: int = 0
    bytes_discarded: int = 0           # tail after the last complete record
    metadata_written: bool = False
    problems: list[str] = field(default_factory=list)
    original_kept: Path | None = None

    def __str__(self) -> str:
        if self.was_complete:
            head = f"{self.mcap_path}: complete, {self.recovered_messages} messages"
        else:
            head = (f"{self.mcap_path}: recovered {self.recovered_messages} messages from "
                    f"{self.chunks_recovered} complete chunks"
                    + (f", skipped {self.chunks_skipped} damaged chunks"
                       if self.chunks_skipped else "")
                    + f", discarded {self.bytes_discarded} of {self.bytes_total} bytes")
        lines = [head] + [f"  {t}: {n}" for t, n in self.topics.items()]
        if self.metadata_written:
            lines.append(f"  wrote {self.bag_dir / md.METADATA_FILE}")
        lines += [f"  note: {p}" for p in self.problems]
        return "\n".join(lines)


def _locate(path: str | os.PathLike) -> tuple[Path, Path]:
    p = Path(path)
    if p.is_dir() and not list(p.glob("*.mcap")):
        left = sorted(p.glob("*.mcap.damaged"))
        if len(left) == 1:  # a repair was interrupted after moving the file aside
            os.replace(left[0], left[0].with_suffix(""))
    try:
        bag_dir, mcap, _ = find_mcap(p)
        return bag_dir, mcap
    except BagMetadataError:
        # metadata.yaml unreadable: the MCAP is the only source of truth
        if p.is_dir():
            found = sorted(p.glob("*.mcap"))
            if len(found) == 1:
                return p, found[0]
        raise


def repair(path: str | os.PathLike, *, keep_original: bool = False,
           chunk_size: int = DEFAULT_CHUNK_SIZE, compression: str = "zstd") -> RepairReport:
    """Make a killed writer's bag readable again; report what was recovered.

    Args:
        path: bag directory (or its MCAP file).
        keep_original: keep the damaged file as ``<name>.mcap.damaged``.
        chunk_size, compression: for the rewritten file.

    Returns:
        a :class:`RepairReport`. A bag that is already complete is left alone (its
        metadata.yaml is regenerated from the MCAP if missing or unreadable).

    Raises:
        BagNotFoundError: no bag there. BagCorruptError: not an MCAP file at all.
    """
    bag_dir, mcap = _locate(path)
    try:  # already fine?
        with BagReader(mcap) as r:
            ok = r.complete
            if ok:
                for _ in r.messages():  # validates every chunk's CRC
                    pass
                report = RepairReport(bag_dir, mcap, True, r.message_count, r.counts,
                                      bytes_total=mcap.stat().st_size)
                if r.metadata is None:
                    _rewrite_metadata(bag_dir, mcap, r)
                    report.metadata_written = True
                return report
    except (BagIncompleteError, BagCorruptError):
        pass

    scan = scan_mcap(mcap)
    damaged = mcap.with_name(mcap.name + ".damaged")
    os.replace(mcap, damaged)
    topics: dict[str, int] = {}
    try:
        with BagWriter(mcap, chunk_size=chunk_size, compression=compression,
                       overwrite=True) as w:
            by_channel = {}
            for cid, ch in sorted(scan.channels.items()):
                schema = scan.schemas.get(ch.schema_id)
                if schema is None:
                    scan.problems.append(f"channel {ch.topic} has no schema; dropped")
                    continue
                w.add_topic(ch.topic, schema.name, ch.metadata.get("offered_qos_profiles", ""),
                            definition=schema.data.decode("utf-8", "replace"),
                            type_hash=ch.metadata.get("topic_type_hash", ""))
                by_channel[cid] = ch.topic
            for m in scan.messages:
                topic = by_channel.get(m.channel_id)
                if topic is None:
                    continue
                w.write(topic, m.log_time, m.data, publish_time_ns=m.publish_time,
                        sequence=m.sequence)
            topics = w.counts
    except BagError:
        os.replace(damaged, mcap)  # leave things as found
        raise
    kept = None
    if keep_original:
        kept = damaged
    else:
        damaged.unlink()
    return RepairReport(
        bag_dir, mcap, False, sum(topics.values()), topics, scan.chunks_ok, scan.chunks_bad,
        scan.size, scan.size - scan.good_bytes, True, list(scan.problems), kept)


def _rewrite_metadata(bag_dir: Path, mcap: Path, r: BagReader) -> None:
    info = md.bag_info(
        file_name=os.path.relpath(mcap, bag_dir),
        topics=[{"name": t.name, "type": t.type, "qos": t.qos, "type_hash": t.type_hash,
                 "count": t.count} for t in r.topics.values()],
        start_ns=r.start_ns, end_ns=r.end_ns)
    md.write_metadata(bag_dir, info)
