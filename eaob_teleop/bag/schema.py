"""ros2msg schema text and type hashes from the .msg files of the ament index, without rclpy.

rosbag2 (``rosbag2_storage_mcap`` / ``rosbag2_cpp``'s local message definition source) stores, as
the MCAP schema of a topic, the type's ``.msg`` file verbatim followed by the definition of every
type it depends on, depth first, each dependency once, in sorted order within a file, each
introduced by a line of 80 ``=`` and a line ``MSG: pkg/Type``::

    <contents of sensor_msgs/msg/JointState.msg>
    ================================================================================
    MSG: std_msgs/Header
    <contents of std_msgs/msg/Header.msg>
    ================================================================================
    MSG: builtin_interfaces/Time
    <contents of builtin_interfaces/msg/Time.msg>

:func:`message_definition` rebuilds exactly that from ``<prefix>/share/<pkg>/msg/<Type>.msg``
(the prefix found through ``ament_index_python`` / ``AMENT_PREFIX_PATH``, else the venv's
``sys.prefix``). :func:`type_hash` reads the REP-2011 ``RIHS01_...`` hash that rosidl wrote next to
the .msg file (``<Type>.json``), which is what Jazzy stores as ``topic_type_hash``.
"""

from __future__ import annotations

import functools
import json
import os
import re
import sys
from pathlib import Path

from .errors import SchemaError

__all__ = ["normalize_type_name", "find_share_dir", "message_definition", "type_hash",
           "SEPARATOR"]

SEPARATOR = "=" * 80

# the same patterns rosbag2 uses (message_definition_cache.cpp)
_TYPENAME_RE = re.compile(r"^([a-zA-Z][a-zA-Z0-9_]*)/((?:msg|srv)/)?([a-zA-Z][a-zA-Z0-9_]*)$")
_FIELD_TYPE_RE = re.compile(r"(?:^|\n)\s*([a-zA-Z0-9_/]+)(?:\[[^\]]*\])?\s+")
_PRIMITIVES = frozenset({
    "bool", "byte", "char", "float32", "float64", "int8", "uint8", "int16", "uint16", "int32",
    "uint32", "int64", "uint64", "string", "wstring"})
_MAX_DEPTH = 50


def normalize_type_name(type_name: str) -> str:
    """``"sensor_msgs/JointState"`` or ``"sensor_msgs/msg/JointState"`` -> the latter.

    Raises:
        SchemaError: not of the form ``pkg/Type`` or ``pkg/msg/Type``.
    """
    pkg, ns, name = _split(type_name)
    return f"{pkg}/{ns}/{name}"


def _split(type_name: str) -> tuple[str, str, str]:
    if not isinstance(type_name, str):
        raise SchemaError(f"message type must be a string like 'sensor_msgs/msg/JointState' "
                          f"(got {type_name!r})")
    m = _TYPENAME_RE.match(type_name)
    if not m:
        raise SchemaError(f"message type {type_name!r} is not of the form 'pkg/msg/Type'")
    return m.group(1), (m.group(2) or "msg/").rstrip("/"), m.group(3)


def _prefixes() -> list[Path]:
    out: list[Path] = []
    for p in os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep):
        if p:
            out.append(Path(p))
    for p in (os.environ.get("VIRTUAL_ENV"), sys.prefix):
        if p:
            out.append(Path(p))
    seen, uniq = set(), []
    for p in out:
        if p not in seen:
            seen.add(p)
            uniq.append(p)
    return uniq


@functools.lru_cache(maxsize=None)
def find_share_dir(package: str) -> Path:
    """The ``share/<package>`` directory of an installed ROS package.

    Raises:
        SchemaError: the package is in neither the ament index nor any prefix.
    """
    try:  # the ament index, as rosbag2 does (ament_index_python imports no rclpy)
        from ament_index_python.packages import get_package_share_directory
        return Path(get_package_share_directory(package))
    except Exception:  # noqa: BLE001 - not installed, or package not registered: fall back
        pass
    for prefix in _prefixes():
        d = prefix / "share" / package
        if d.is_dir():
            return d
    raise SchemaError(f"message package {package!r} not found in the ament index "
                      f"(AMENT_PREFIX_PATH) nor under {sys.prefix}/share")


@functools.lru_cache(maxsize=None)
def _load_msg(type_name: str) -> str:
    pkg, ns, name = _split(type_name)
    path = find_share_dir(pkg) / ns / f"{name}.msg"
    try:
        return path.read_text(encoding="utf-8")
    except OSError:
        raise SchemaError(f"no .msg definition for {type_name!r} (looked for {path})") from None


def _dependencies(text: str, package: str) -> list[str]:
    deps = set()
    for m in _FIELD_TYPE_RE.finditer(text):
        t = m.group(1)
        if t in _PRIMITIVES:
            continue
        deps.add(t if "/" in t else f"{package}/{t}")
    return sorted(deps)


@functools.lru_cache(maxsize=None)
def message_definition(type_name: str) -> str:
    """The full ros2msg schema text of a type, with its dependencies, as rosbag2 writes it.

    Args:
        type_name: ``"sensor_msgs/msg/JointState"`` (or ``"sensor_msgs/JointState"``).

    Raises:
        SchemaError: the type, or one of its dependencies, has no .msg file.
    """
    seen: set[str] = set()

    def append(name: str, depth: int) -> str:
        if depth <= 0:
            raise SchemaError(f"dependency depth limit reached resolving {type_name!r}")
        text = _load_msg(name)
        result = text
        for dep in _dependencies(text, _split(name)[0]):
            if dep not in seen:
                seen.add(dep)
                result += "\n" + SEPARATOR + "\nMSG: " + dep + "\n" + append(dep, depth - 1)
        return result

    return append(type_name, _MAX_DEPTH)


@functools.lru_cache(maxsize=None)
def type_hash(type_name: str) -> str:
    """The REP-2011 type hash ``"RIHS01_<sha256>"`` rosidl generated for a type, or ``""``.

    rosbag2 (Jazzy) stores it as the channel metadata ``topic_type_hash`` and as
    ``type_description_hash`` in metadata.yaml; an empty string is what it writes when unknown.
    """
    full = normalize_type_name(type_name)
    pkg, ns, name = _split(full)
    try:
        path = find_share_dir(pkg) / ns / f"{name}.json"
        doc = json.loads(path.read_text(encoding="utf-8"))
        for entry in doc.get("type_hashes", []):
            if entry.get("type_name") == full:
                return str(entry.get("hash_string", ""))
    except (OSError, ValueError, SchemaError, AttributeError):
        pass
    return ""


#: eaob_teleop_msgs/Estimate field -> the core Estimate attribute it carries (one mapping for
#: the recorder, the run bag, replay and the nodes)
ESTIMATE_FIELDS = {"position": "q", "velocity": "qd", "acceleration": "qdd",
                   "external_torque": "te", "external_torque_derivatives": "te_derivs",
                   "friction_torque": "tf", "theta": "theta", "viscous": "vv", "coulomb": "vc",
                   "covariance_diagonal": "p_diag", "innovation": "innovation", "nis": "nis",
                   "contact": "contact", "healthy": "healthy"}
