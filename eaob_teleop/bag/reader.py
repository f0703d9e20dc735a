"""BagReader: topics, counts and messages of a rosbag2-layout MCAP bag, with clear errors.

A finished bag is read through its summary (chunk indexes, statistics) with mcap's seeking
reader, chunk CRCs validated. A bag whose writer was killed has no summary: opening it raises
:class:`~eaob_teleop.bag.errors.BagIncompleteError` unless ``allow_incomplete=True``, which
scans the file and serves every message up to the last complete chunk (what
:func:`~eaob_teleop.bag.repair` would keep). Missing, truncated or damaged files raise the
package's errors (all ``ValueError``), never a library traceback.
"""

from __future__ import annotations

import io
import os
import struct
from collections.abc import Iterable, Iterator
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, NamedTuple

from mcap.data_stream import ReadDataStream
from mcap.exceptions import McapError
from mcap.opcode import Opcode
from mcap.reader import make_reader
from mcap.records import Channel, Chunk, Footer, Message, Metadata, Schema
from mcap.stream_reader import breakup_chunk

from . import metadata as md
from .errors import BagCorruptError, BagError, BagIncompleteError, BagMetadataError
from .errors import BagNotFoundError
from .writer import TopicInfo

__all__ = ["BagReader", "BagMessage", "DecodedBagMessage", "to_dict", "find_mcap", "scan_mcap",
           "ScanResult", "MAGIC"]

MAGIC = b"\x89MCAP0\r\n"
# what a damaged file can make the libraries raise while parsing
_LOW_LEVEL = (McapError, struct.error, ValueError, EOFError, IndexError, KeyError,
              UnicodeDecodeError, MemoryError, OverflowError)
try:  # zstandard / lz4 decompression errors
    import zstandard
    _LOW_LEVEL = _LOW_LEVEL + (zstandard.ZstdError,)
except ImportError:  # pragma: no cover
    pass
try:
    import lz4.frame  # noqa: F401
    _LOW_LEVEL = _LOW_LEVEL + (RuntimeError,)
except ImportError:  # pragma: no cover
    pass


class BagMessage(NamedTuple):
    """One recorded message: topic, log time (ns), type name, CDR bytes (and publish time)."""

    topic: str
    t_ns: int
    type: str
    data: bytes
    publish_ns: int = 0
    sequence: int = 0


class DecodedBagMessage(NamedTuple):
    """One recorded message, decoded (an mcap_ros2 message object, or a dict)."""

    topic: str
    t_ns: int
    type: str
    msg: Any


def to_dict(msg: Any) -> Any:
    """An mcap_ros2 decoded message (nested objects with ``__slots__``) as nested dicts."""
    slots = getattr(type(msg), "__slots__", None)
    if slots and hasattr(msg, "_type"):
        return {name: to_dict(getattr(msg, name)) for name in slots}
    if isinstance(msg, list):
        return [to_dict(v) for v in msg]
    return msg


def find_mcap(path: str | os.PathLike) -> tuple[Path, Path, dict[str, Any] | None]:
    """``(bag_dir, mcap_path, metadata-or-None)`` of a bag directory or an MCAP file.

    Raises:
        BagNotFoundError: no such directory / file, or no MCAP in the directory.
        BagMetadataError: metadata.yaml is invalid, or names several files (split bags).
    """
    p = Path(path)
    if p.is_file():
        info = None
        try:
            cand = md.load_metadata(p.parent)
            if p.name in cand["relative_file_paths"]:
                info = cand
        except (FileNotFoundError, BagMetadataError):
            pass
        return p.parent, p, info
    if not p.is_dir():
        raise BagNotFoundError(f"bag {p} does not exist")
    try:
        info = md.load_metadata(p)
    except FileNotFoundError:
        info = None
    except OSError as exc:
        raise BagMetadataError(f"{p / md.METADATA_FILE}: cannot read ({exc})") from None
    if info is not None:
        files = info["relative_file_paths"]
        if len(files) != 1:
            raise BagMetadataError(f"{p / md.METADATA_FILE}: {len(files)} files "
                                   f"{files}; split bags are not supported")
        mcap = p / files[0]
        if not mcap.is_file():
            raise BagNotFoundError(f"{p / md.METADATA_FILE} names {files[0]!r}, which does not "
                                   f"exist in {p}")
        return p, mcap, info
    found = sorted(p.glob("*.mcap"))
    if not found:
        raise BagNotFoundError(f"{p} holds neither metadata.yaml nor an .mcap file")
    if len(found) > 1:
        raise BagMetadataError(f"{p} has no metadata.yaml and several .mcap files "
                               f"{[f.name for f in found]}; say which one to open")
    return p, found[0], None


@dataclass
class ScanResult:
    """What a linear scan of an MCAP file found, up to the first damage."""

    schemas: dict[int, Schema] = field(default_factory=dict)
    channels: dict[int, Channel] = field(default_factory=dict)
    messages: list[Message] = field(default_factory=list)
    metadata: list[Metadata] = field(default_factory=list)
    chunks_ok: int = 0
    chunks_bad: int = 0
    complete: bool = False       # footer reached
    data_end: bool = False       # DataEnd reached (data section complete)
    good_bytes: int = 0          # offset after the last record that parsed
    size: int = 0
    problems: list[str] = field(default_factory=list)


def scan_mcap(path: str | os.PathLike, *, validate_crcs: bool = True) -> ScanResult:
    """Read an MCAP file record by record, stopping at the first truncated or damaged record.

    Chunks whose framing is intact but whose CRC or compressed payload is bad are skipped (and
    counted in ``chunks_bad``); a truncated record ends the scan.

    Raises:
        BagNotFoundError: no such file.
        BagCorruptError: the file does not start with the MCAP magic.
    """
    path = Path(path)
    res = ScanResult()
    try:
        data = path.read_bytes()
    except FileNotFoundError:
        raise BagNotFoundError(f"{path} does not exist") from None
    except OSError as exc:
        raise BagNotFoundError(f"cannot read {path}: {exc}") from None
    res.size = len(data)
    if data[:len(MAGIC)] != MAGIC:
        raise BagCorruptError(f"{path} is not an MCAP file (bad magic "
                              f"{data[:8].hex(' ') or 'empty file'})")
    pos = len(MAGIC)
    res.good_bytes = pos
    view = memoryview(data)
    while True:
        if pos + 9 > len(data):
            if pos < len(data):
                res.problems.append(f"truncated record header at byte {pos}")
            break
        opcode = data[pos]
        (length,) = struct.unpack_from("<Q", data, pos + 1)
        body_start, body_end = pos + 9, pos + 9 + length
        if body_end > len(data):
            res.problems.append(f"record 0x{opcode:02x} at byte {pos} is truncated "
                                f"({len(data) - body_start} of {length} bytes)")
            break
        stream = ReadDataStream(io.BytesIO(view[body_start:body_end]))
        try:
            if opcode == Opcode.CHUNK:
                chunk = Chunk.read(stream)
                try:
                    records = breakup_chunk(chunk, validate_crc=validate_crcs)
                except _LOW_LEVEL as exc:
                    res.chunks_bad += 1
                    res.problems.append(f"chunk at byte {pos} skipped: "
                                        f"{type(exc).__name__}: {exc}")
                    records = []
                else:
                    res.chunks_ok += 1
                for r in records:
                    _take(res, r)
            elif opcode in (Opcode.SCHEMA, Opcode.CHANNEL, Opcode.MESSAGE, Opcode.METADATA):
                reader = {Opcode.SCHEMA: Schema.read, Opcode.CHANNEL: Channel.read,
                          Opcode.METADATA: Metadata.read}.get(opcode)
                rec = reader(stream) if reader else Message.read(stream, length)
                _take(res, rec)
            elif opcode == Opcode.DATA_END:
                res.data_end = True
            elif opcode == Opcode.FOOTER:
                Footer.read(stream)
                res.complete = data[body_end:body_end + len(MAGIC)] == MAGIC
                res.good_bytes = body_end
                break
            elif opcode == 0:
                res.problems.append(f"invalid record opcode 0x00 at byte {pos}")
                break
            # other records (indexes, statistics, attachments, summary) are not needed here
        except _LOW_LEVEL as exc:
            res.problems.append(f"record 0x{opcode:02x} at byte {pos} is damaged: "
                                f"{type(exc).__name__}: {exc}")
            break
        pos = body_end
        res.good_bytes = pos
    return res


def _take(res: ScanResult, rec: Any) -> None:
    if isinstance(rec, Schema):
        res.schemas[rec.id] = rec
    elif isinstance(rec, Channel):
        res.channels[rec.id] = rec
    elif isinstance(rec, Message):
        res.messages.append(rec)
    elif isinstance(rec, Metadata):
        res.metadata.append(rec)


class BagReader:
    """Read a rosbag2-layout MCAP bag (a directory with metadata.yaml, or an .mcap file).

    Args:
        path: bag directory or MCAP file.
        validate_crcs: check chunk CRCs while reading (a mismatch raises BagCorruptError).
        allow_incomplete: open a bag without summary (writer killed) by scanning it; every
            message up to the last complete chunk is served.

    Raises:
        BagNotFoundError, BagIncompleteError, BagCorruptError, BagMetadataError.

    Attributes:
        bag_dir, mcap_path: where the bag is.
        metadata: the ``rosbag2_bagfile_information`` mapping of metadata.yaml, or None.
        complete: False when opened with ``allow_incomplete`` on a bag without summary.
    """

    def __init__(self, path: str | os.PathLike, *, validate_crcs: bool = True,
                 allow_incomplete: bool = False) -> None:
        self.bag_dir, self.mcap_path, self.metadata = find_mcap(path)
        self._validate = validate_crcs
        self._file = None
        self._scan: ScanResult | None = None
        self._summary = None
        try:
            size = self.mcap_path.stat().st_size
            with open(self.mcap_path, "rb") as f:
                head = f.read(len(MAGIC))
                f.seek(max(0, size - len(MAGIC)))
                tail = f.read(len(MAGIC))
        except OSError as exc:
            raise BagNotFoundError(f"cannot read {self.mcap_path}: {exc}") from None
        if size == 0:
            raise BagIncompleteError(f"{self.mcap_path} is empty (writer killed before its "
                                     f"first record?)")
        if head != MAGIC:
            raise BagCorruptError(f"{self.mcap_path} is not an MCAP file (bad magic "
                                  f"{head.hex(' ')})")
        self.complete = size >= 2 * len(MAGIC) + 9 and tail == MAGIC
        if self.complete:
            try:
                self._file = open(self.mcap_path, "rb")  # noqa: SIM115 - closed in close()
                self._reader = make_reader(self._file, validate_crcs=validate_crcs)
                self._summary = self._reader.get_summary()
            except _LOW_LEVEL as exc:
                self.close()
                raise BagCorruptError(f"{self.mcap_path}: summary section is damaged "
                                      f"({type(exc).__name__}: {exc}); try "
                                      f"eaob_teleop.bag.repair") from None
            if self._summary is None or self._summary.statistics is None:
                # valid MCAP without summary / statistics (third-party writer): scan it
                self.close()
                self._scan = scan_mcap(self.mcap_path, validate_crcs=validate_crcs)
        else:
            if not allow_incomplete:
                raise BagIncompleteError(
                    f"{self.mcap_path} has no summary (its writer was killed or is still "
                    f"writing); run eaob_teleop.bag.repair({str(self.bag_dir)!r}) or open it "
                    f"with allow_incomplete=True")
            self._scan = scan_mcap(self.mcap_path, validate_crcs=validate_crcs)
        self._build_topics()

    # -- topics ---------------------------------------------------------------------------------
    def _build_topics(self) -> None:
        if self._scan is not None:
            schemas, channels = self._scan.schemas, self._scan.channels
            counts: dict[int, int] = {}
            for m in self._scan.messages:
                counts[m.channel_id] = counts.get(m.channel_id, 0) + 1
            times = [m.log_time for m in self._scan.messages]
            self.start_ns = min(times) if times else 0
            self.end_ns = max(times) if times else 0
        else:
            s = self._summary
            schemas, channels = s.schemas, s.channels
            counts = dict(s.statistics.channel_message_counts)
            self.start_ns = s.statistics.message_start_time
            self.end_ns = s.statistics.message_end_time
        self._topics: dict[str, TopicInfo] = {}
        self._types: dict[int, str] = {}
        for cid, ch in sorted(channels.items()):
            schema = schemas.get(ch.schema_id)
            type_name = schema.name if schema is not None else ""
            definition = schema.data.decode("utf-8", "replace") if schema is not None else ""
            self._types[cid] = type_name
            self._topics[ch.topic] = TopicInfo(
                ch.topic, type_name, md.parse_qos(ch.metadata.get("offered_qos_profiles")),
                ch.metadata.get("topic_type_hash", ""), counts.get(cid, 0), definition)

    @property
    def topics(self) -> dict[str, TopicInfo]:
        """Topic name -> :class:`TopicInfo` (type, offered QoS, type hash, count, definition)."""
        return dict(self._topics)

    @property
    def counts(self) -> dict[str, int]:
        """Messages per topic."""
        return {n: t.count for n, t in self._topics.items()}

    @property
    def message_count(self) -> int:
        return sum(t.count for t in self._topics.values())

    @property
    def duration_ns(self) -> int:
        return max(0, self.end_ns - self.start_ns) if self.message_count else 0

    # -- messages -------------------------------------------------------------------------------
    def _check_topics(self, topics: Iterable[str] | str | None) -> list[str] | None:
        if topics is None:
            return None
        topics = [topics] if isinstance(topics, str) else list(topics)
        unknown = [t for t in topics if t not in self._topics]
        if unknown:
            raise BagError(f"{self.mcap_path}: no topic {unknown[0]!r} "
                           f"(topics: {list(self._topics)})")
        return topics

    def messages(self, topics: Iterable[str] | str | None = None, start_ns: int | None = None,
                 end_ns: int | None = None) -> Iterator[BagMessage]:
        """Messages in log-time order, as ``(topic, t_ns, type, cdr_bytes, ...)``.

        Args:
            topics: topic names to keep (default all).
            start_ns, end_ns: half-open log-time window ``[start_ns, end_ns)``.

        Raises:
            BagError: unknown topic. BagCorruptError: a damaged chunk met while reading.
        """
        wanted = self._check_topics(topics)
        if self._scan is not None:
            yield from self._scan_messages(wanted, start_ns, end_ns)
            return
        if self._file is None:
            raise BagError(f"{self.mcap_path}: reader is closed")
        it = self._reader.iter_messages(topics=wanted, starting_at=start_ns,
                                        ending_before=end_ns, log_time_order=True)
        while True:
            try:
                _schema, channel, m = next(it)
            except StopIteration:
                return
            except _LOW_LEVEL as exc:
                raise BagCorruptError(f"{self.mcap_path}: damaged chunk "
                                      f"({type(exc).__name__}: {exc}); "
                                      f"eaob_teleop.bag.repair can drop it") from None
            yield BagMessage(channel.topic, m.log_time, self._types.get(channel.id, ""),
                             m.data, m.publish_time, m.sequence)

    def _scan_messages(self, wanted, start_ns, end_ns) -> Iterator[BagMessage]:
        chans = self._scan.channels
        order = sorted(range(len(self._scan.messages)),
                       key=lambda i: self._scan.messages[i].log_time)  # stable: file order ties
        for i in order:
            m = self._scan.messages[i]
            ch = chans.get(m.channel_id)
            if ch is None:
                continue
            if wanted is not None and ch.topic not in wanted:
                continue
            if start_ns is not None and m.log_time < start_ns:
                continue
            if end_ns is not None and m.log_time >= end_ns:
                continue
            yield BagMessage(ch.topic, m.log_time, self._types.get(ch.id, ""), m.data,
                             m.publish_time, m.sequence)

    def decoded_messages(self, topics: Iterable[str] | str | None = None,
                         start_ns: int | None = None, end_ns: int | None = None, *,
                         as_dict: bool = False) -> Iterator[DecodedBagMessage]:
        """:meth:`messages`, decoded with mcap_ros2 from the bag's own schemas.

        Args:
            as_dict: yield nested dicts instead of mcap_ros2 message objects.

        Raises:
            BagCorruptError: a message does not decode with its schema.
        """
        from mcap_ros2._dynamic import generate_dynamic
        decoders: dict[str, Any] = {}
        for bm in self.messages(topics, start_ns, end_ns):
            dec = decoders.get(bm.topic)
            if dec is None:
                info = self._topics[bm.topic]
                try:
                    dec = generate_dynamic(info.type, info.definition)[info.type]
                except Exception as exc:  # noqa: BLE001 - parser errors of a bad schema
                    raise BagCorruptError(f"{self.mcap_path}: schema of {bm.topic} "
                                          f"({info.type}) does not parse: {exc}") from None
                decoders[bm.topic] = dec
            try:
                msg = dec(bm.data)
            except Exception as exc:  # noqa: BLE001 - truncated / mismatched CDR
                raise BagCorruptError(f"{self.mcap_path}: message on {bm.topic} at "
                                      f"{bm.t_ns} ns does not decode as {bm.type}: "
                                      f"{type(exc).__name__}: {exc}") from None
            yield DecodedBagMessage(bm.topic, bm.t_ns, bm.type, to_dict(msg) if as_dict else msg)

    # -- lifetime -------------------------------------------------------------------------------
    def close(self) -> None:
        if self._file is not None:
            self._file.close()
            self._file = None

    def __enter__(self) -> BagReader:
        return self

    def __exit__(self, *exc) -> None:
        self.close()

    def __repr__(self) -> str:
        return (f"BagReader({str(self.mcap_path)!r}, topics={len(self._topics)}, "
                f"messages={self.message_count}, complete={self.complete})")
