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

Write errors (a full disk: ENOSPC / EDQUOT; EIO; ...): every OSError of a write, a chunk flush or
closing raises :class:`BagIOError` (a :class:`BagWriteError` that names the file and the errno
text, with ``errno`` and ``lost``: the messages given to :meth:`BagWriter.write` that will not be
in the bag). The file is first cut back to the end of its last complete chunk (everything in it
stays readable), the writer stops taking messages, and :meth:`BagWriter.close` still finishes that
prefix (rosbag2 record, summary, metadata.yaml). So that the finish fits on a full disk, the writer
keeps a space reserve allocated past the end of the file (Linux ``fallocate`` with
``FALLOC_FL_KEEP_SIZE``: the file's size and bytes are unchanged, the blocks are held) of about
twice what the summary and metadata.yaml would take; every write first extends that allocation,
so a full disk fails the allocation, before any byte of the chunk is written, and the reserve is
still there for the summary. The reserve is released at close. Where ``fallocate`` is not
supported the writer goes without it; if the finish then fails too, the file is left cut back to
its last complete chunk (``BagReader(..., allow_incomplete=True)`` reads it, repair restores it).
"""

from __future__ import annotations

import ctypes
import errno as _errno
import os
import sys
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

__all__ = ["BagWriter", "BagIOError", "TopicInfo", "resolve_layout", "LIBRARY",
           "DEFAULT_CHUNK_SIZE"]

LIBRARY = "eaob_teleop.bag (python mcap)"
#: rosbag2_storage_mcap / mcap C++ default chunk size
DEFAULT_CHUNK_SIZE = 768 * 1024
_MSG_OVERHEAD = 1 + 8 + 2 + 4 + 8 + 8  # opcode, length, channel id, sequence, two times
_COMPRESSION = {"zstd": CompressionType.ZSTD, "lz4": CompressionType.LZ4,
                "none": CompressionType.NONE, "": CompressionType.NONE, None: CompressionType.NONE}


class BagIOError(BagWriteError):
    """The OS refused a write of the bag (ENOSPC, EDQUOT, EIO, ...).

    Attributes:
        path: the file that could not be written.
        errno, strerror: of the OSError.
        lost: messages per topic given to :meth:`BagWriter.write` that will not be in the bag
            (those of the chunk that could not be written, and the message of the call that
            raised).
    """

    def __init__(self, message: str, *, path: Path, os_error: OSError,
                 lost: Mapping[str, int] | None = None) -> None:
        super().__init__(message)
        self.path = Path(path)
        self.errno = os_error.errno
        self.strerror = os_error.strerror
        self.lost: dict[str, int] = dict(lost or {})


def _libc_fallocate():
    """libc's ``fallocate(fd, mode, offset, len)`` (Linux), or None."""
    if not sys.platform.startswith("linux"):
        return None
    try:
        libc = ctypes.CDLL(None, use_errno=True)
        fn = getattr(libc, "fallocate64", None) or libc.fallocate
    except (OSError, AttributeError):  # pragma: no cover - no glibc
        return None
    fn.argtypes = [ctypes.c_int, ctypes.c_int, ctypes.c_int64, ctypes.c_int64]
    fn.restype = ctypes.c_int
    return fn


_FALLOCATE = _libc_fallocate()
_FALLOC_FL_KEEP_SIZE = 1
_RESERVE_STEP = 64 * 1024      # the allocation past the end grows in steps of this much
_PAGE = 4096
#: errnos of fallocate that mean "not supported here": the writer goes on without a reserve
_NO_FALLOCATE = {_errno.EOPNOTSUPP, _errno.ENOSYS, _errno.EINVAL, _errno.ENODEV,
                 getattr(_errno, "ENOTSUP", _errno.EOPNOTSUPP)}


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
    """What mcap's Writer writes to: each call goes straight to the file descriptor.

    With ``reserve`` > 0 the file's blocks are allocated (fallocate, KEEP_SIZE) up to ``reserve``
    bytes past every write before it is made: a full disk fails the allocation (OSError, nothing
    of the write done) and the reserve stays for what :meth:`BagWriter.close` writes.
    """

    def __init__(self, path: Path, fsync: bool, reserve: int = 0) -> None:
        self._file = open(path, "wb", buffering=0)  # noqa: SIM115 - closed by BagWriter.close
        self._pos = 0
        self._fsync = fsync
        self.reserve = reserve
        self._allocated = 0      # blocks allocated up to this offset (page multiple)
        self._fallocate = _FALLOCATE if reserve > 0 else None

    def _allocate(self, end: int) -> None:
        need = end + self.reserve
        if self._fallocate is None or need <= self._allocated:
            return
        fd = self._file.fileno()
        err = 0
        # a step ahead (one call per _RESERVE_STEP written), else just what this write needs
        for target in (-(-(need + _RESERVE_STEP) // _PAGE) * _PAGE, -(-need // _PAGE) * _PAGE):
            while True:
                if self._fallocate(fd, _FALLOC_FL_KEEP_SIZE, self._allocated,
                                   target - self._allocated) == 0:
                    self._allocated = target
                    return
                err = ctypes.get_errno()
                if err != _errno.EINTR:
                    break
            if err in _NO_FALLOCATE:
                self._fallocate = None  # not on this file system: go on without a reserve
                return
            if err not in (_errno.ENOSPC, _errno.EDQUOT):
                break
        raise OSError(err, os.strerror(err))

    def write(self, data) -> int:
        view = memoryview(data)
        n = len(view)
        self._allocate(self._pos + n)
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

    def rollback(self, pos: int) -> None:
        """Cut the file back to ``pos`` (a failed write's partial bytes go) and write on from
        there; then hold the reserve past it again if the disk lets us."""
        fd = self._file.fileno()
        if os.fstat(fd).st_size > pos:  # (a same-size truncate would release the reserve)
            os.ftruncate(fd, pos)
            self._allocated = min(self._allocated, pos)
        self._file.seek(pos)
        self._pos = pos
        try:
            self._allocate(pos)
        except OSError:
            pass  # the finish tries anyway

    def close(self) -> None:
        try:
            if self._allocated > self._pos:  # release the reserve (size and bytes unchanged)
                os.ftruncate(self._file.fileno(), self._pos)
        except OSError:
            pass
        finally:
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
        space_reserve: keep space allocated past the end of the file for the finish (see the
            module docstring); False = none.

    Raises:
        BagWriteError: the bag exists (without ``overwrite``), bad arguments.
        BagIOError: the OS refused to create or write it (a :class:`BagWriteError` too).

    After a :class:`BagIOError` from :meth:`write` or :meth:`flush` the file holds the complete
    chunks written before it, :attr:`counts` say what is in them, further writes raise
    BagIOError and :meth:`close` finishes the file (see :attr:`write_error`, :attr:`finished`).

    Example::

        with BagWriter("bags/session1") as bag:
            bag.add_topic("/master/joint_states", "sensor_msgs/msg/JointState")
            bag.write("/master/joint_states", 1_000_000, {"position": [0.1, 0.2]})
    """

    def __init__(self, path: str | os.PathLike, *, chunk_size: int = DEFAULT_CHUNK_SIZE,
                 compression: str | None = "zstd", chunk_interval_ns: int | None = None,
                 overwrite: bool = False, fsync: bool = False,
                 custom_data: Mapping[str, str] | None = None,
                 ros_distro: str | None = None, space_reserve: bool = True) -> None:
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
        # what the finish needs room for, so far (see _summary_bound)
        self._schema_bytes = self._channel_bytes = self._index_bytes = 0
        self._sink = None
        try:
            self.bag_dir.mkdir(parents=True, exist_ok=True)
            if meta_path.exists():  # a stale metadata.yaml must not outlive a crash of this run
                meta_path.unlink()
            self._sink = _UnbufferedSink(self.mcap_path, fsync,
                                         self._summary_bound() if space_reserve else 0)
            self._mcap = McapWriter(self._sink, chunk_size=2**62,
                                    compression=_COMPRESSION[key], enable_data_crcs=True)
            self._mcap.start(profile="ros2", library=LIBRARY)
        except OSError as exc:
            if self._sink is not None:
                self._sink.close()
            raise BagIOError(f"cannot create bag {self.mcap_path}: {exc}", path=self.mcap_path,
                             os_error=exc) from None
        self._space_reserve = space_reserve
        self._schemas: dict[str, int] = {}      # type -> schema id
        self._definitions: dict[str, str] = {}  # type -> definition text
        self._encoders: dict[str, _Encoder] = {}
        self._topics: dict[str, dict[str, Any]] = {}  # name -> name/type/qos/type_hash/count/id
        self._chunk_bytes = 0
        self._chunk_t0: int | None = None
        self._start_ns: int | None = None
        self._end_ns: int | None = None
        self._closed = False
        self._error: BagIOError | None = None  # the write error that stopped the writer
        self._finishable = True                 # the file and mcap's state are back in step
        self._finished = False                  # summary and footer written
        self._checkpoint()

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
            BagWriteError: bad name, the topic exists with another type, or the writer stopped
                after a write error.
            SchemaError: the type cannot be found.
        """
        self._check_open()
        if self._error is not None:
            raise BagWriteError(f"bag {self.mcap_path} stopped after a write error "
                                f"({self._error}); no topic can be added")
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
            self._schema_bytes += 32 + len(type_name) + len(text.encode("utf-8"))
        digest = type_hash if type_hash is not None else _type_hash(type_name)
        qos_text = md.serialize_qos(profiles)
        channel_id = self._mcap.register_channel(
            topic=name, message_encoding="cdr", schema_id=self._schemas[type_name],
            metadata={"offered_qos_profiles": qos_text, "topic_type_hash": digest})
        self._topics[name] = {"name": name, "type": type_name, "qos": profiles,
                              "type_hash": digest, "count": 0, "id": channel_id}
        self._channel_bytes += 96 + len(name) + len(qos_text) + len(digest)
        self._update_reserve()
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
            BagIOError: the chunk could not be written (see the class docstring), or the writer
                stopped after such an error.
        """
        self._check_open()
        if self._error is not None:
            raise BagIOError(f"bag {self.mcap_path} stopped after a write error "
                             f"({self._error})", path=self.mcap_path,
                             os_error=OSError(self._error.errno, self._error.strerror),
                             lost={topic: 1})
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
            try:
                self.flush()  # a chunk spans less than chunk_interval_ns of log time
            except BagIOError as exc:
                exc.lost[topic] = exc.lost.get(topic, 0) + 1  # this message is not in it either
                raise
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
        """Close the chunk in progress (if it holds messages) and hand it to the OS.

        Raises:
            BagIOError: the OS refused it (the writer stops; see the class docstring). After
                such an error, flush does nothing.
        """
        self._check_open()
        if self._error is not None:
            return
        had_messages = self._chunk_t0 is not None
        try:
            self._mcap.flush()
        except OSError as exc:
            raise self._fail(exc, "cannot write") from None
        self._chunk_bytes = 0
        self._chunk_t0 = None
        if had_messages:
            self._index_bytes += self._chunk_index_bytes()
        self._checkpoint()

    # -- write errors ---------------------------------------------------------------------------
    def _summary_bound(self) -> int:
        """More than the finish writes (the rosbag2 record, DataEnd, the summary: schemas,
        channels, statistics, chunk / metadata indexes, offsets; the footer; then
        metadata.yaml): twice an estimate of it, plus 16 KiB."""
        topics = len(getattr(self, "_topics", ()))
        return 16 * 1024 + 2 * (self._schema_bytes + self._channel_bytes + self._index_bytes
                                + 10 * topics + 2 * (1024 + 640 * topics))

    def _chunk_index_bytes(self) -> int:
        """Size of the summary's chunk index for the chunk just written."""
        try:
            n = len(self._mcap._Writer__chunk_indices[-1].message_index_offsets)
        except (AttributeError, IndexError):  # pragma: no cover - another mcap version
            n = len(self._topics)
        return 96 + 10 * n

    def _update_reserve(self) -> None:
        if self._space_reserve and self._error is None:
            self._sink.reserve = self._summary_bound()

    def _checkpoint(self) -> None:
        """Remember what is on disk now (the end of a complete chunk): the file's end, counts,
        times and mcap's running statistics, so that a failed write can go back to it."""
        self._ck_pos = self._sink.tell()
        self._ck_counts = {n: t["count"] for n, t in self._topics.items()}
        self._ck_times = (self._start_ns, self._end_ns)
        self._ck_mcap = self._mcap_state()
        self._update_reserve()

    def _mcap_state(self) -> tuple | None:
        try:  # mcap.writer.Writer's own state (name-mangled); None if its layout changed
            w = self._mcap
            st = w._Writer__statistics
            return (st.message_count, st.chunk_count, st.message_start_time,
                    st.message_end_time, dict(st.channel_message_counts),
                    w._Writer__data_section_crc, len(w._Writer__chunk_indices))
        except AttributeError:  # pragma: no cover - another mcap version
            return None

    def _restore_mcap(self) -> bool:
        state = self._ck_mcap
        if state is None:  # pragma: no cover - another mcap version
            return False
        try:
            w = self._mcap
            st = w._Writer__statistics
            (st.message_count, st.chunk_count, st.message_start_time, st.message_end_time,
             counts, crc, n_chunks) = state
            st.channel_message_counts.clear()
            st.channel_message_counts.update(counts)
            w._Writer__data_section_crc = crc
            del w._Writer__chunk_indices[n_chunks:]
            w._Writer__chunk_builder.reset()
            w._Writer__record_builder.end()  # whatever a failed write left built
            return True
        except AttributeError:  # pragma: no cover - another mcap version
            return False

    def _fail(self, exc: OSError, what: str) -> BagIOError:
        """A write failed: go back to the last checkpoint (file, counts, mcap state) and stop."""
        lost = {n: t["count"] - self._ck_counts.get(n, 0) for n, t in self._topics.items()
                if t["count"] > self._ck_counts.get(n, 0)}
        for n, t in self._topics.items():
            t["count"] = self._ck_counts.get(n, 0)
        self._start_ns, self._end_ns = self._ck_times
        self._chunk_bytes = 0
        self._chunk_t0 = None
        try:
            self._sink.rollback(self._ck_pos)
        except OSError:
            self._finishable = False  # what the file ends with is unknown: leave it to repair
        if not self._restore_mcap():
            self._finishable = False
        self._error = BagIOError(f"{what} {self.mcap_path}: {exc}", path=self.mcap_path,
                                 os_error=exc, lost=lost)
        return self._error

    @property
    def write_error(self) -> BagIOError | None:
        """The error that stopped the writer (None while it writes)."""
        return self._error

    @property
    def finished(self) -> bool:
        """The MCAP got its summary and footer (at :meth:`close`)."""
        return self._finished

    # -- closing --------------------------------------------------------------------------------
    def info(self) -> dict[str, Any]:
        """The ``rosbag2_bagfile_information`` mapping for what was written so far."""
        return md.bag_info(
            file_name=os.path.relpath(self.mcap_path, self.bag_dir),
            topics=list(self._topics.values()), start_ns=self._start_ns or 0,
            end_ns=self._end_ns or 0, custom_data=self._custom_data,
            ros_distro=self._ros_distro)

    def close(self, *, custom_data: Mapping[str, str] | None = None) -> None:
        """Write the rosbag2 metadata record, the summary and metadata.yaml; idempotent.

        After a write error this finishes what is on disk (the complete chunks); a writer that
        stopped that way raises nothing more here unless the finish fails too.

        Args:
            custom_data: entries added to metadata.yaml's ``custom_data`` (e.g. what a caller
                could not write), str -> str.

        Raises:
            BagIOError: the last chunk, the finish or metadata.yaml could not be written. The
                file is then cut back to its last complete chunk (no summary: repair restores
                it) or, if only metadata.yaml failed, complete without it.
        """
        if self._closed:
            return
        if custom_data:
            if not all(isinstance(k, str) and isinstance(v, str)
                       for k, v in custom_data.items()):
                raise BagWriteError(f"custom_data must map str to str (got {custom_data!r})")
            self._custom_data = {**(self._custom_data or {}), **custom_data}
        error: BagIOError | None = None
        if self._error is None:
            try:
                self.flush()
            except BagIOError as exc:
                error = exc  # the complete chunks are still finished below
        info = self.info()
        try:
            if self._finishable:
                self._sink.reserve = 0  # the finish may use the reserve
                try:
                    self._mcap.add_metadata("rosbag2", {
                        "serialized_metadata": md.dump_metadata(info, wrap=False),
                        "ROS_DISTRO": info["ros_distro"]})
                    self._mcap.finish()
                    self._sink.flush()
                    self._finished = True
                except OSError as exc:
                    error = error or BagIOError(f"cannot finish {self.mcap_path}: {exc}",
                                                path=self.mcap_path, os_error=exc)
                    try:  # a clean prefix of complete chunks, as a killed writer leaves it
                        self._sink.rollback(self._ck_pos)
                    except OSError:
                        pass
            elif error is None:
                e = self._error
                error = BagIOError(f"cannot finish {self.mcap_path}: left without summary after "
                                   f"{e}", path=self.mcap_path,
                                   os_error=OSError(e.errno, e.strerror))
        finally:
            self._closed = True
            self._sink.close()
        if self._finished:
            meta = self.bag_dir / md.METADATA_FILE
            try:
                md.write_metadata(self.bag_dir, info)
            except OSError as exc:
                try:
                    meta.with_name(md.METADATA_FILE + ".tmp").unlink(missing_ok=True)
                except OSError:
                    pass
                error = error or BagIOError(f"cannot write {meta}: {exc}", path=meta,
                                            os_error=exc)
        if error is not None:
            raise error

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

