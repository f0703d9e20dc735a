"""rosbag2 ``metadata.yaml`` (format version 9, as Jazzy writes it) and QoS profile serialization.

The layout follows ``rosbag2_storage``'s YAML encoder (``yaml.hpp`` / ``qos.cpp``, version 9):
``rosbag2_bagfile_information`` with, in this order, ``version``, ``storage_identifier``,
``duration.nanoseconds``, ``starting_time.nanoseconds_since_epoch``, ``message_count``,
``topics_with_message_count`` (``topic_metadata``: ``name``, ``type``, ``serialization_format``,
``offered_qos_profiles`` as a YAML list of policy *names*, ``type_description_hash``; and
``message_count``), ``compression_format``, ``compression_mode``, ``relative_file_paths``,
``files`` (``path``, ``starting_time``, ``duration``, ``message_count``), ``custom_data`` and
``ros_distro``. MCAP chunk compression is a storage option, so ``compression_*`` stay ``""`` as
rosbag2 leaves them. Inside the MCAP the same QoS list is a YAML *string* in the channel
metadata ``offered_qos_profiles`` (``serialize_rclcpp_qos_vector``).
"""

from __future__ import annotations

import os
from collections.abc import Mapping, Sequence
from pathlib import Path
from typing import Any

import yaml

from .errors import BagMetadataError, BagWriteError

__all__ = [
    "METADATA_VERSION", "METADATA_FILE", "INFINITE_DURATION", "DEFAULT_QOS", "qos_profiles",
    "serialize_qos", "parse_qos", "bag_info", "dump_metadata", "load_metadata",
    "write_metadata", "yaml_problem",
]

METADATA_VERSION = 9
METADATA_FILE = "metadata.yaml"
#: rmw's RMW_DURATION_INFINITE as rosbag2 serializes it (sec, nsec)
INFINITE_DURATION = {"sec": 9223372036, "nsec": 854775807}

#: rclpy's default publisher profile (QoSProfile(depth=10)), in rosbag2's v9 notation
DEFAULT_QOS: dict[str, Any] = {
    "history": "keep_last",
    "depth": 10,
    "reliability": "reliable",
    "durability": "volatile",
    "deadline": dict(INFINITE_DURATION),
    "lifespan": dict(INFINITE_DURATION),
    "liveliness": "automatic",
    "liveliness_lease_duration": dict(INFINITE_DURATION),
    "avoid_ros_namespace_conventions": False,
}

# policy names by rmw enum value (rmw/types.h), as rmw_qos_*_policy_to_str spells them
_POLICIES = {
    "history": ("system_default", "keep_last", "keep_all"),
    "reliability": ("system_default", "reliable", "best_effort", "unknown", "best_available"),
    "durability": ("system_default", "transient_local", "volatile", "unknown", "best_available"),
    "liveliness": ("system_default", "automatic", "", "manual_by_topic", "unknown",
                   "best_available"),
}
_DURATIONS = ("deadline", "lifespan", "liveliness_lease_duration")


def _policy(key: str, value: Any, where: str) -> str:
    names = _POLICIES[key]
    if hasattr(value, "name") and not isinstance(value, str):  # rclpy / rosbags enums
        value = value.name
    if isinstance(value, bool):
        raise BagWriteError(f"{where}.{key}: expected a policy name {names} (got {value!r})")
    if isinstance(value, int):
        if 0 <= value < len(names) and names[value]:
            return names[value]
    elif isinstance(value, str):
        v = value.lower()
        if v in names or v == "unknown":
            return v
    raise BagWriteError(f"{where}.{key}: expected one of {[n for n in names if n]} "
                        f"(got {value!r})")


def _duration(key: str, value: Any, where: str) -> dict[str, int]:
    if value is None or value == "infinite":
        return dict(INFINITE_DURATION)
    if isinstance(value, Mapping) and set(value) == {"sec", "nsec"}:
        sec, nsec = value["sec"], value["nsec"]
    elif isinstance(value, int) and not isinstance(value, bool) and value >= 0:
        sec, nsec = divmod(value, 1_000_000_000)
    else:
        raise BagWriteError(f"{where}.{key}: expected {{sec, nsec}}, integer nanoseconds or "
                            f"'infinite' (got {value!r})")
    if not all(isinstance(x, int) and not isinstance(x, bool) and x >= 0 for x in (sec, nsec)):
        raise BagWriteError(f"{where}.{key}: sec and nsec must be non-negative integers "
                            f"(got {value!r})")
    return {"sec": int(sec), "nsec": int(nsec)}


def _one_profile(p: Any, where: str) -> dict[str, Any]:
    if not isinstance(p, Mapping):
        raise BagWriteError(f"{where}: a QoS profile is a mapping of policies (got {p!r})")
    unknown = set(p) - set(DEFAULT_QOS)
    if unknown:
        raise BagWriteError(f"{where}: unknown QoS keys {sorted(unknown)}; "
                            f"known: {list(DEFAULT_QOS)}")
    out = dict(DEFAULT_QOS)
    for key, value in p.items():
        if key in _POLICIES:
            out[key] = _policy(key, value, where)
        elif key in _DURATIONS:
            out[key] = _duration(key, value, where)
        elif key == "depth":
            if not isinstance(value, int) or isinstance(value, bool) or value < 0:
                raise BagWriteError(f"{where}.depth: expected a non-negative integer "
                                    f"(got {value!r})")
            out[key] = int(value)
        else:  # avoid_ros_namespace_conventions
            if not isinstance(value, bool):
                raise BagWriteError(f"{where}.{key}: expected a bool (got {value!r})")
            out[key] = value
    return {k: (dict(v) if isinstance(v, dict) else v) for k, v in out.items()}


def qos_profiles(qos: Any, where: str = "qos") -> list[dict[str, Any]]:
    """Normalize the offered QoS of a topic to rosbag2's v9 list of profiles.

    Args:
        qos: None (one profile: rclpy's default, reliable / volatile / keep_last 10), a mapping
            of policies (missing ones take that default; policies by name or rmw enum value,
            durations as ``{sec, nsec}``, integer ns or ``"infinite"``), a list of such
            mappings (one per publisher; ``[]`` = unknown), or the YAML text rosbag2 stores.
        where: what to call the value in error messages.

    Raises:
        BagWriteError: unknown key, bad policy name, negative depth, ...
    """
    if qos is None:
        return [_one_profile({}, where)]
    if isinstance(qos, str):
        try:
            qos = yaml.safe_load(qos) if qos.strip() else []
        except yaml.YAMLError as exc:
            raise BagWriteError(f"{where}: not valid YAML ({yaml_problem(exc)})") from None
        if qos is None:
            qos = []
    if isinstance(qos, Mapping):
        return [_one_profile(qos, where)]
    if isinstance(qos, Sequence) and not isinstance(qos, (str, bytes)):
        return [_one_profile(p, f"{where}[{i}]") for i, p in enumerate(qos)]
    raise BagWriteError(f"{where}: expected None, a QoS mapping or a list of them (got {qos!r})")


def serialize_qos(profiles: list[dict[str, Any]]) -> str:
    """The channel-metadata form: a YAML block sequence, ``"[]"`` when empty (as yaml-cpp)."""
    if not profiles:
        return "[]"
    return yaml.safe_dump(profiles, sort_keys=False, default_flow_style=False).rstrip("\n")


def parse_qos(text: str | None) -> list[dict[str, Any]]:
    """Inverse of :func:`serialize_qos`, tolerant: unreadable text gives ``[]``."""
    if not text:
        return []
    try:
        return qos_profiles(text)
    except BagWriteError:
        return []


def bag_info(*, file_name: str, topics: Sequence[Mapping[str, Any]], start_ns: int,
             end_ns: int, custom_data: Mapping[str, str] | None = None,
             ros_distro: str | None = None) -> dict[str, Any]:
    """The ``rosbag2_bagfile_information`` mapping for a single-file MCAP bag.

    Args:
        file_name: the MCAP file, relative to the bag directory.
        topics: per topic ``name``, ``type``, ``qos`` (normalized list), ``type_hash``, ``count``.
        start_ns, end_ns: first and last log time (ns); both 0 for an empty bag.
    """
    total = int(sum(int(t["count"]) for t in topics))
    duration = max(0, int(end_ns) - int(start_ns)) if total else 0
    start = int(start_ns) if total else 0
    return {
        "version": METADATA_VERSION,
        "storage_identifier": "mcap",
        "duration": {"nanoseconds": duration},
        "starting_time": {"nanoseconds_since_epoch": start},
        "message_count": total,
        "topics_with_message_count": [
            {"topic_metadata": {"name": t["name"], "type": t["type"],
                                "serialization_format": "cdr",
                                "offered_qos_profiles": [dict(p) for p in t["qos"]],
                                "type_description_hash": t.get("type_hash", "")},
             "message_count": int(t["count"])}
            for t in topics],
        "compression_format": "",
        "compression_mode": "",
        "relative_file_paths": [file_name],
        "files": [{"path": file_name, "starting_time": {"nanoseconds_since_epoch": start},
                   "duration": {"nanoseconds": duration}, "message_count": total}],
        "custom_data": dict(custom_data) if custom_data else None,
        "ros_distro": ros_distro or os.environ.get("ROS_DISTRO") or "jazzy",
    }


def dump_metadata(info: Mapping[str, Any], *, wrap: bool = True) -> str:
    """YAML text of the metadata; ``wrap=False`` gives the inner mapping (the MCAP record form)."""
    doc = {"rosbag2_bagfile_information": dict(info)} if wrap else dict(info)
    return yaml.safe_dump(doc, sort_keys=False, default_flow_style=False, width=1 << 16)


def write_metadata(bag_dir: str | os.PathLike, info: Mapping[str, Any]) -> Path:
    """Write ``bag_dir/metadata.yaml`` atomically (temporary file + rename)."""
    path = Path(bag_dir) / METADATA_FILE
    tmp = path.with_name(METADATA_FILE + ".tmp")
    tmp.write_text(dump_metadata(info), encoding="utf-8")
    os.replace(tmp, path)
    return path


_REQUIRED = ("version", "storage_identifier", "relative_file_paths", "topics_with_message_count")


def yaml_problem(exc: yaml.YAMLError) -> str:
    """A YAML error in one line: the problem and where (``line L, column C``), for messages that
    end up as one line on a command line's stderr (PyYAML's own text spans several lines)."""
    problem = getattr(exc, "problem", None) or str(exc)
    mark = getattr(exc, "problem_mark", None)
    where = f" at line {mark.line + 1}, column {mark.column + 1}" if mark is not None else ""
    return " ".join(f"{problem}{where}".split())


def load_metadata(bag_dir: str | os.PathLike) -> dict[str, Any]:
    """Read and check ``bag_dir/metadata.yaml``; returns the inner mapping.

    Raises:
        BagMetadataError: unreadable YAML, missing keys, or not an MCAP bag.
        FileNotFoundError: no metadata.yaml (callers turn it into their own error).
    """
    path = Path(bag_dir) / METADATA_FILE
    try:
        text = path.read_text(encoding="utf-8")
    except UnicodeDecodeError as exc:
        raise BagMetadataError(f"{path}: not a text file (byte {exc.start} is not UTF-8)") from None
    try:
        doc = yaml.safe_load(text)
    except yaml.YAMLError as exc:
        raise BagMetadataError(f"{path}: not valid YAML ({yaml_problem(exc)})") from None
    info = doc.get("rosbag2_bagfile_information") if isinstance(doc, dict) else None
    if not isinstance(info, dict):
        raise BagMetadataError(f"{path}: no 'rosbag2_bagfile_information' mapping")
    missing = [k for k in _REQUIRED if k not in info]
    if missing:
        raise BagMetadataError(f"{path}: missing keys {missing}")
    if info["storage_identifier"] != "mcap":
        raise BagMetadataError(f"{path}: storage_identifier is "
                               f"{info['storage_identifier']!r}, only 'mcap' is supported")
    files = info["relative_file_paths"]
    if not isinstance(files, list) or not files or not all(isinstance(f, str) for f in files):
        raise BagMetadataError(f"{path}: relative_file_paths must be a non-empty list of names "
                               f"(got {files!r})")
    return info
