"""BagWriter: rosbag2-layout MCAP bags (profile ros2, ros2msg schemas, cdr, zstd chunks).

A bag is a directory ``<dir>/metadata.yaml`` + ``<dir>/<dir name>_0.mcap``, as ``ros2 bag record
-s mcap -o <dir>`` (Jazzy) lays it out; a path ending in ``.mcap`` writes that file and puts the
metadata.yaml next to it (so ``DIR/run.mcap`` makes ``DIR`` a bag too).

What is in the MCAP, as rosbag2_storage_mcap writes it:
- header profile ``ros2``; one schema per type: encoding ``ros2msg``, the full definition text
  with dependencies (:func:`~eaob_teleop.bag.schema.message_definition`);
- one channel per topic: message encoding ``cdr``, metadata ``offered_qos_profiles`` (YAML) and
  ``topic_type_hash`` (``RIHS01_...``);
- messages with log time = receive time and publish time, integer nanoseconds;
- chunks compressed (zstd by default) with CRCs, message indexes, a data-section CRC, and at
  close a ``rosbag2``
  metadata record (``serialized_metadata``, ``ROS_DISTRO``), the statistics (per-channel counts),
  chunk / metadata indexes and summary offsets.

Crash safety: every complete record goes to the OS as soon as it is built (the file is written
unbuffered, a chunk in one write), so a writer killed with SIGKILL leaves a file that holds every
chunk finished before the kill; :func:`~eaob_teleop.bag.repair` restores the summary and
metadata.yaml from it. Chunks are closed when ``chunk_size`` bytes or ``chunk_interval_ns`` of
log time have accumulated, or on :meth:`BagWriter.flush`, which bounds what a kill can lose.
"""

from __future__ import annotations

import os
from collections.abc import Mapping
from pathlib import Path
from typing import Any, NamedTuple

from mcap.writer import CompressionType
from mcap.writer import Writer as McapWriter

from . import metadata as md
from .cdr import fast_encoder
from .errors import BagWriteError, SchemaError
from .schema import message_definition, normalize_type_name
from .schema import type_hash as _type_hash

__all__ = ["BagWriter", "TopicInfo", "resolve_layout", "LIBRARY", "DEFAULT_CHUNK_SIZE"]

LIBRARY = "eaob_teleop.bag (python mcap)"
#: rosbag2_storage_mcap / mcap C++ default chunk size
DEFAULT_CHUNK_SIZE = 768 * 1024
_MSG_OVERHEAD = 1 + 8 + 2 + 4 + 8 + 8  # opcode, length, channel id, sequence, two times
_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE, "": CompressionType.NONE, None: CompressionType.NONE}


class TopicInfo(NamedTuple):
    """A topic of a bag: name, type, offered QoS (rosbag2 v9 list), type hash, count."""

    name: str
    type: str
    qos: list
    type_hash: str
    count: int
    definition: str = ""


def resolve_layout(path: str | os.PathLike) -> tuple[Path, Path]:
    """``(bag_dir, mcap_path)`` for a bag directory or a ``*.mcap`` file path."""
    p = Path(path)
    if p.suffix == ".mcap":
        return p.parent, p
    return p, p / f"{p.name}_0.mcap"


class _UnbufferedSink:
    """What mcap's Writer writes to: each call goes straight to the file descriptor."""

    def __init__(self, path: Path, fsync: bool) -> None:
        self._file = open(path, "wb", buffering=0)  # noqa: SIM115 - closed by BagWriter.close
        self._pos = 0
        self._fsync = fsync

    def write(self, data) -> int:
        view = memoryview(data)
        n = len(view)
        while view:
            written = self._file.write(view)
            view = view[written:]
        self._pos += n
        return n

    def tell(self) -> int:
        return self._pos

    def flush(self) -> None:
        if self._fsync:
            os.fsync(self._file.fileno())

    def close(self) -> None:
        self._file.close()


def _check_time(value: Any, what: str) -> int:
    if isinstance(value, bool) or not isinstance(value, int):
        try:
            import numpy as np
            if isinstance(value, np.integer):
                value = int(value)
        except ImportError:  # pragma: no cover
            pass
    if isinstance(value, bool) or not isinstance(value, int):
        raise BagWriteError(f"{what} must be integer nanoseconds (got {value!r} of type "
                            f"{type(value).__name__})")
    if not 0 <= value < 2**64:
        raise BagWriteError(f"{what} must be in [0, 2**64) ns (got {value})")
    return value


def _plain(value: Any) -> Any:
    """numpy arrays / scalars and tuples -> lists and Python scalars, recursively."""
    if isinstance(value, Mapping):
        return {k: _plain(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [_plain(v) for v in value]
    tolist = getattr(value, "tolist", None)  # numpy arrays and scalars
    if tolist is not None and not isinstance(value, (bytes, bytearray, str)):
        return tolist()
    return value


class _Encoder:
    """dict / object -> CDR bytes for one type: the direct encoder of :mod:`.cdr` when the type
    is one of its own and the bag's schema lays it out as its table does, for the input it takes;
    else (and for any input it does not take) the generic serializer, field names checked first,
    which also makes the errors for bad input."""

    def __init__(self, type_name: str, definition: str) -> None:
        self._fast = fast_encoder(type_name, definition)
        from mcap_ros2._dynamic import _for_each_msgdef, serialize_dynamic
        try:
            self._encode = serialize_dynamic(type_name, definition)[type_name]
            defs: dict[str, Any] = {}
            _for_each_msgdef(type_name, definition, lambda name, short, m: (
                defs.__setitem__(name, m), defs.__setitem__(short, m)))
        except Exception as exc:  # noqa: BLE001 - the parser's own errors, re-raised as ours
            raise SchemaError(f"cannot build a CDR encoder for {type_name!r}: {exc}") from None
        self._defs = defs
        self._type = type_name

    def _check(self, value: Any, type_name: str, where: str) -> None:
        spec = self._defs.get(type_name)
        if spec is None or not isinstance(value, Mapping):
            return
        fields = {f.name: f for f in spec.fields}
        unknown = [k for k in value if k not in fields]
        if unknown:
            raise BagWriteError(f"{where}: no field {unknown[0]!r} in {type_name} "
                                f"(fields: {list(fields)})")
        for name, f in fields.items():
            if name in value and not f.type.is_primitive_type():
                sub = f"{f.type.pkg_name}/{f.type.type}"
                items = value[name] if f.type.is_array else [value[name]]
                if f.type.is_array and not isinstance(items, (list, tuple)):
                    continue
                for i, item in enumerate(items):
                    self._check(item, sub, f"{where}.{name}" + (f"[{i}]" if f.type.is_array
                                                                 else ""))

    def __call__(self, message: Any, where: str) -> bytes:
        if self._fast is not None:
            payload = self._fast(message)
            if payload is not None:
                return payload
        if isinstance(message, Mapping):
            message = _plain(message)
        self._check(message, self._type, where)
        try:
            return self._encode(message)
        except Exception as exc:  # noqa: BLE001 - struct / type errors of the encoder
            raise BagWriteError(f"{where}: cannot encode as {self._type}: "
                                f"{type(exc).__name__}: {exc}") from None


class BagWriter:
    """Write a rosbag2-layout MCAP bag.

    Args:
        path: bag directory (created; the MCAP is ``<path>/<name>_0.mcap``), or a ``*.mcap``
            file path (metadata.yaml goes next to it).
        chunk_size: uncompressed bytes per chunk before it is compressed and written.
        compression: ``"zstd"`` (default), ``"lz4"`` or ``"none"``.
        chunk_interval_ns: also close a chunk once its messages span this much log time (bounds
            the data a killed writer loses); None = size only.
        overwrite: replace an existing MCAP file / metadata.yaml instead of refusing.
        fsync: fsync after every chunk (survives power loss, not only a killed process).
        custom_data: ``custom_data`` of metadata.yaml (str -> str).
        ros_distro: ``ros_distro`` of metadata.yaml (default ``$ROS_DISTRO`` or ``jazzy``).

    Raises:
        BagWriteError: the bag exists (without ``overwrite``), bad arguments, or an OS error.

    Example::

        with BagWriter("bags/session1") as bag:
            bag.add_topic("/master/joint_states", "sensor_msgs/msg/JointState")
            bag.write("/master/joint_states", 1_000_000, {"position": [0.1, 0.2]})
    """

    def __init__(self, path: str | os.PathLike, *, chunk_size: int = DEFAULT_CHUNK_SIZE,
                 compression: str | None = "zstd", chunk_interval_ns: int | None = None,
                 overwrite: bool = False, fsync: bool = False,
                 custom_data: Mapping[str, str] | None = None,
                 ros_distro: str | None = None) -> None:
        if isinstance(chunk_size, bool) or not isinstance(chunk_size, int) or chunk_size < 1:
            raise BagWriteError(f"chunk_size must be a positive integer (got {chunk_size!r})")
        key = compression.lower() if isinstance(compression, str) else compression
        if key not in _COMPRESSION:
            raise BagWriteError(f"compression must be 'zstd', 'lz4' or 'none' "
                                f"(got {compression!r})")
        if chunk_interval_ns is not None:
            chunk_interval_ns = _check_time(chunk_interval_ns, "chunk_interval_ns")
        if custom_data is not None and not all(
                isinstance(k, str) and isinstance(v, str) for k, v in custom_data.items()):
            raise BagWriteError(f"custom_data must map str to str (got {custom_data!r})")
        self.bag_dir, self.mcap_path = resolve_layout(path)
        self._chunk_size = chunk_size
        self._chunk_interval = chunk_interval_ns
        self._custom_data = dict(custom_data) if custom_data else None
        self._ros_distro = ros_distro
        meta_path = self.bag_dir / md.METADATA_FILE
        if not overwrite:
            for p in (self.mcap_path, meta_path):
                if p.exists():
                    raise BagWriteError(f"{p} exists; choose a new bag path or pass "
                                        f"overwrite=True")
        try:
            self.bag_dir.mkdir(parents=True, exist_ok=True)
            if meta_path.exists():  # a stale metadata.yaml must not outlive a crash of this run
                meta_path.unlink()
            self._sink = _UnbufferedSink(self.mcap_path, fsync)
        except OSError as exc:
            raise BagWriteError(f"cannot create bag {self.mcap_path}: {exc}") from None
        self._mcap = McapWriter(self._sink, chunk_size=2**62, compression=_COMPRESSION[key],
                                enable_data_crcs=True)
        self._mcap.start(profile="ros2", library=LIBRARY)
        self._schemas: dict[str, int] = {}      # type -> schema id
        self._definitions: dict[str, str] = {}  # type -> definition text
        self._encoders: dict[str, _Encoder] = {}
        self._topics: dict[str, dict[str, Any]] = {}  # name -> name/type/qos/type_hash/count/id
        self._chunk_bytes = 0
        self._chunk_t0: int | None = None
        self._start_ns: int | None = None
        self._end_ns: int | None = None
        self._closed = False

    # -- topics ---------------------------------------------------------------------------------
    def add_topic(self, name: str, type_name: str, qos: Any = None, *,
                  definition: str | None = None, type_hash: str | None = None) -> TopicInfo:
        """Register a topic (an MCAP schema for its type, a channel for the topic).

        Args:
            name: fully qualified topic name, e.g. ``"/master/joint_states"``.
            type_name: ``"sensor_msgs/msg/JointState"`` (``"pkg/Type"`` is accepted).
            qos: offered QoS profile(s), see :func:`~eaob_teleop.bag.metadata.qos_profiles`.
            definition: ros2msg text to use instead of resolving it from the ament index.
            type_hash: ``RIHS01_...`` to use instead of the installed one.

        Returns:
            the topic's :class:`TopicInfo`. Adding a topic again with the same type returns it.

        Raises:
            BagWriteError: bad name, or the topic exists with another type.
            SchemaError: the type cannot be found.
        """
        self._check_open()
        if not isinstance(name, str) or not name.startswith("/") or any(
                c.isspace() for c in name) or len(name) < 2:
            raise BagWriteError(f"topic name must be absolute, like '/master/joint_states' "
                                f"(got {name!r})")
        type_name = normalize_type_name(type_name)
        if name in self._topics:
            t = self._topics[name]
            if t["type"] != type_name:
                raise BagWriteError(f"topic {name!r} already added with type {t['type']!r}, "
                                    f"not {type_name!r}")
            return self._info(t)
        profiles = md.qos_profiles(qos, f"qos of {name}")
        if type_name not in self._schemas:
            text = definition if definition is not None else message_definition(type_name)
            self._schemas[type_name] = self._mcap.register_schema(
                name=type_name, encoding="ros2msg", data=text.encode("utf-8"))
            self._definitions[type_name] = text
        digest = type_hash if type_hash is not None else _type_hash(type_name)
        channel_id = self._mcap.register_channel(
            topic=name, message_encoding="cdr", schema_id=self._schemas[type_name],
            metadata={"offered_qos_profiles": md.serialize_qos(profiles),
                      "topic_type_hash": digest})
        self._topics[name] = {"name": name, "type": type_name, "qos": profiles,
                              "type_hash": digest, "count": 0, "id": channel_id}
        return self._info(self._topics[name])

    def _info(self, t: dict[str, Any]) -> TopicInfo:
        return TopicInfo(t["name"], t["type"], [dict(p) for p in t["qos"]], t["type_hash"],
                         t["count"], self._definitions.get(t["type"], ""))

    @property
    def topics(self) -> dict[str, TopicInfo]:
        """Registered topics with their message counts so far."""
        return {n: self._info(t) for n, t in self._topics.items()}

    @property
    def counts(self) -> dict[str, int]:
        """Messages written per topic so far (what metadata.yaml will say)."""
        return {n: t["count"] for n, t in self._topics.items()}

    @property
    def message_count(self) -> int:
        return sum(t["count"] for t in self._topics.values())

    # -- messages -------------------------------------------------------------------------------
    def write(self, topic: str, t_ns: int, data: Any, *, publish_time_ns: int | None = None,
              sequence: int = 0) -> None:
        """Write one message.

        Args:
            topic: a topic added with :meth:`add_topic`.
            t_ns: log (receive) time, integer nanoseconds.
            data: CDR bytes (e.g. a raw rclpy subscription's message, with its 4-byte
                encapsulation header), or the message as a dict / object with the type's fields
                (missing fields take their defaults).
            publish_time_ns: publish (send) time; default ``t_ns``.
            sequence: publisher sequence number (MCAP message ``sequence``, uint32).

        Raises:
            BagWriteError: unknown topic, bad time, bytes that are not CDR, unknown field, a
                value that does not fit its field, or a closed writer.
        """
        self._check_open()
        t = self._topics.get(topic)
        if t is None:
            raise BagWriteError(f"topic {topic!r} was not added (known: {list(self._topics)})")
        t_ns = _check_time(t_ns, f"log time of a message on {topic}")
        pub = t_ns if publish_time_ns is None else _check_time(
            publish_time_ns, f"publish time of a message on {topic}")
        if isinstance(sequence, bool) or not isinstance(sequence, int) or not (
                0 <= sequence < 2**32):
            raise BagWriteError(f"sequence on {topic} must be an integer in [0, 2**32) "
                                f"(got {sequence!r})")
        if isinstance(data, (bytes, bytearray, memoryview)):
            payload = bytes(data)
            if len(payload) < 4 or payload[0] != 0 or payload[1] > 3:
                raise BagWriteError(
                    f"message on {topic} is not CDR: expected a 4-byte encapsulation header "
                    f"00 0x ..., got {payload[:4].hex(' ') or 'no bytes'}")
        else:
            enc = self._encoders.get(t["type"])
            if enc is None:
                enc = self._encoders[t["type"]] = _Encoder(t["type"],
                                                           self._definitions[t["type"]])
            payload = enc(data, f"message on {topic}")
        if (self._chunk_interval is not None and self._chunk_t0 is not None
                and abs(t_ns - self._chunk_t0) >= self._chunk_interval):
            self.flush()  # a chunk spans less than chunk_interval_ns of log time
        self._mcap.add_message(channel_id=t["id"], log_time=t_ns, data=payload,
                               publish_time=pub, sequence=sequence)
        t["count"] += 1
        self._start_ns = t_ns if self._start_ns is None else min(self._start_ns, t_ns)
        self._end_ns = t_ns if self._end_ns is None else max(self._end_ns, t_ns)
        self._chunk_bytes += _MSG_OVERHEAD + len(payload)
        if self._chunk_t0 is None:
            self._chunk_t0 = t_ns
        if self._chunk_bytes >= self._chunk_size:
            self.flush()

    def flush(self) -> None:
        """Close the chunk in progress (if it holds messages) and hand it to the OS."""
        self._check_open()
        try:
            self._mcap.flush()
        except OSError as exc:
            raise BagWriteError(f"cannot write {self.mcap_path}: {exc}") from None
        self._chunk_bytes = 0
        self._chunk_t0 = None

    # -- closing --------------------------------------------------------------------------------
    def info(self) -> dict[str, Any]:
        """The ``rosbag2_bagfile_information`` mapping for what was written so far."""
        return md.bag_info(
            file_name=os.path.relpath(self.mcap_path, self.bag_dir),
            topics=list(self._topics.values()), start_ns=self._start_ns or 0,
            end_ns=self._end_ns or 0, custom_data=self._custom_data,
            ros_distro=self._ros_distro)

    def close(self) -> None:
        """Write the rosbag2 metadata record, the summary and metadata.yaml; idempotent."""
        if self._closed:
            return
        info = self.info()
        try:
            self._mcap.flush()
            self._mcap.add_metadata("rosbag2", {
                "serialized_metadata": md.dump_metadata(info, wrap=False),
                "ROS_DISTRO": info["ros_distro"]})
            self._mcap.finish()
            self._sink.flush()
        except OSError as exc:
            raise BagWriteError(f"cannot finish {self.mcap_path}: {exc}") from None
        finally:
            self._closed = True
            self._sink.close()
        try:
            md.write_metadata(self.bag_dir, info)
        except OSError as exc:
            raise BagWriteError(f"cannot write {self.bag_dir / md.METADATA_FILE}: {exc}") \
                from None

    @property
    def closed(self) -> bool:
        return self._closed

    def _check_open(self) -> None:
        if self._closed:
            raise BagWriteError(f"bag {self.mcap_path} is closed")

    def __enter__(self) -> BagWriter:
        return self

    def __exit__(self, *exc) -> None:
        # finish the file even when the body raised: everything written so far stays readable
        self.close()

    def __repr__(self) -> str:
        state = "closed" if self._closed else "open"
        return (f"BagWriter({str(self.mcap_path)!r}, {state}, topics={len(self._topics)}, "
                f"messages={self.message_count})")

