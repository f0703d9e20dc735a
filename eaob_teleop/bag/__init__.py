"""Bags: MCAP in rosbag2 layout, written and read without rclpy.

- :class:`BagWriter`: ``bags/<session>/metadata.yaml`` + ``<session>_0.mcap`` (profile ros2,
  ros2msg schemas with dependencies, cdr, zstd chunks with CRCs, QoS and type hash in the channel
  metadata, the ``rosbag2`` metadata record), messages as CDR bytes or dicts; per-topic counts.
- :class:`BagReader`: topics, counts, messages in log-time order (raw CDR or decoded), clear
  errors for missing / incomplete / corrupt bags.
- :func:`repair`: a bag whose writer was killed -> every message up to the last complete chunk,
  a valid summary and metadata.yaml, and a :class:`RepairReport`.
- :func:`write_timeseries_bag`: offline run data (dicts per topic) -> a bag in one call.
- :mod:`.cdr`: the direct CDR encoder / decoder of the graph's own types (JointState, Estimate,
  TeleopPacket, RelayStats, Clock), BagWriter's and load_session's fast path.
- :mod:`.schema` (definitions and type hashes from the ament index), :mod:`.metadata`
  (metadata.yaml v9 and QoS), :mod:`.errors`.
"""

from __future__ import annotations

import heapq
import os
from collections.abc import Iterable, Mapping
from pathlib import Path
from typing import Any

from .errors import (BagCorruptError, BagError, BagIncompleteError, BagMetadataError,
                     BagNotFoundError, BagWriteError, SchemaError)
from .metadata import load_metadata
from .reader import BagMessage, BagReader, DecodedBagMessage, to_dict
from .repair import RepairReport, repair
from .schema import message_definition, type_hash
from .writer import BagWriter, TopicInfo

__all__ = [
    "BagWriter", "BagReader", "BagMessage", "DecodedBagMessage", "TopicInfo", "repair",
    "RepairReport", "write_timeseries_bag", "stamp", "to_dict", "message_definition",
    "type_hash", "load_metadata",
    "BagError", "BagNotFoundError", "BagIncompleteError", "BagCorruptError", "BagMetadataError",
    "BagWriteError", "SchemaError",
]


def stamp(t_ns: int) -> dict[str, int]:
    """Integer nanoseconds -> a ``builtin_interfaces/msg/Time`` dict ``{sec, nanosec}``."""
    sec, nanosec = divmod(int(t_ns), 1_000_000_000)
    return {"sec": sec, "nanosec": nanosec}


def write_timeseries_bag(path: str | os.PathLike,
                         topics: Mapping[str, tuple[str, Iterable[tuple[int, Any]]]], *,
                         qos: Mapping[str, Any] | None = None, overwrite: bool = True,
                         **writer_options: Any) -> Path:
    """Write offline run data to a bag in one call.

    Args:
        path: ``DIR/run.mcap`` (metadata.yaml goes to ``DIR``) or a bag directory.
        topics: topic name -> ``(type name, [(t_ns, message dict or CDR bytes), ...])``; each
            list in time order or not (all topics are merged into log-time order).
        qos: optional topic name -> offered QoS (see :func:`.metadata.qos_profiles`).
        overwrite: replace an existing bag at ``path`` (a re-run writes the same place).
        writer_options: passed to :class:`BagWriter` (``chunk_size``, ``compression``, ...).

    Returns:
        the MCAP file's path.

    Raises:
        BagWriteError / SchemaError: as :class:`BagWriter` (bad type, field, time, ...).
    """
    qos = qos or {}
    with BagWriter(path, overwrite=overwrite, **writer_options) as w:
        streams = []
        for order, (name, spec) in enumerate(topics.items()):
            try:
                type_name, samples = spec
            except (TypeError, ValueError):
                raise BagWriteError(f"topics[{name!r}] must be (type name, [(t_ns, message), "
                                    f"...]) (got {type(spec).__name__})") from None
            w.add_topic(name, type_name, qos.get(name))
            samples = sorted(list(samples), key=lambda s: _time_key(s, name))
            streams.append(_keyed(samples, order, name))
        for t_ns, _order, _i, name, msg in heapq.merge(*streams):
            w.write(name, t_ns, msg)
        return w.mcap_path


def _keyed(samples: list, order: int, name: str):
    return ((int(t), order, i, name, msg) for i, (t, msg) in enumerate(samples))


def _time_key(sample: Any, name: str) -> int:
    try:
        t, _ = sample
    except (TypeError, ValueError):
        raise BagWriteError(f"samples of {name!r} must be (t_ns, message) pairs "
                            f"(got {sample!r:.80})") from None
    if isinstance(t, bool) or not hasattr(t, "__index__"):
        raise BagWriteError(f"time of a sample of {name!r} must be integer nanoseconds "
                            f"(got {t!r})")
    return int(t)
