"""Message authentication for what moves a device: the teleop packets between the sites and the
torque commands of a site's own chain (HMAC-SHA256, RFC 2104, Python's ``hmac``).

There is no SROS2 in the PyPI Fast DDS (no security plugins), and any participant of the ROS
domain can publish on any topic; so the application authenticates what controls a device. Both
sites read one per-session secret from a key file (:func:`load_key`; the parameter is the file's
path, the secret is never logged, never a parameter value, never in a bag).

- A teleop packet's ``mac`` (hex) covers the sender's role (``header.frame_id``), ``seq``,
  ``send_stamp`` and the four arrays (:func:`packet_mac`). It does not cover ``header.stamp``:
  the delay relay stamps each delivery there and forwards everything else untouched. A replayed
  packet carries a valid code but not a newer ``seq`` (the receiver's packet gate refuses it), a
  packet from beyond the future tolerance is refused by its stamp check.
- A device's readiness for its controller (eaob_teleop_msgs/Ready on ``ready_signed``) and a
  request to a safety service (eaob_teleop_msgs/srv/AuthTrigger: ``~/clear_estop_auth``,
  ``~/reset_auth``) carry a code over what they say and a stamp that must be newer than the last
  accepted one (:func:`ready_mac`, :func:`request_mac`).
- A torque command (sensor_msgs/JointState, which has no field for it) carries its code in
  ``header.frame_id`` as ``hmac-sha256:<hex>`` (:func:`command_tag`) over the device's role, the
  stamp, the joint names and the efforts; a replayed command is older than the last accepted.

Every code is domain-separated by a prefix naming the message kind and version, so a code made
for one kind is never valid for another.
"""

from __future__ import annotations

import hashlib
import hmac
import os
import stat
import struct
from typing import Iterable, Sequence

__all__ = ["COMMAND_TAG_PREFIX", "MIN_KEY_BYTES", "command_tag", "load_key", "packet_mac",
           "ready_mac", "request_mac", "RequestGuard", "verify_command", "verify_packet", "verify_ready", "verify_request"]

#: the shortest secret accepted (bytes), the HMAC-SHA256 guidance of RFC 2104 section 3 (>= L/2)
MIN_KEY_BYTES = 16
#: what a signed torque command's ``header.frame_id`` starts with
COMMAND_TAG_PREFIX = "hmac-sha256:"
_PACKET = b"eaob_teleop/TeleopPacket/v1\x00"
_COMMAND = b"eaob_teleop/torque_cmd/v1\x00"
_READY = b"eaob_teleop/Ready/v1\x00"
_REQUEST = b"eaob_teleop/AuthTrigger/v1\x00"


def load_key(path: str) -> tuple[bytes, list[str]]:
    """The secret in the file at ``path`` (its bytes, trailing whitespace stripped) and the
    warnings about the file (readable by group or others). Raises ValueError naming the path and
    the reason, never the content."""
    try:
        with open(path, "rb") as fh:
            key = fh.read().rstrip()
        mode = os.stat(path).st_mode
    except OSError as exc:
        raise ValueError(f"auth_key_file {path!r}: cannot read it ({exc.strerror})") from None
    if len(key) < MIN_KEY_BYTES:
        raise ValueError(f"auth_key_file {path!r}: the key has {len(key)} bytes, at least "
                         f"{MIN_KEY_BYTES} are needed (e.g. head -c 32 /dev/urandom | base64 > FILE)")
    warnings = []
    if mode & (stat.S_IRGRP | stat.S_IROTH):
        warnings.append(f"auth_key_file {path!r} is readable by other users (chmod 600 it)")
    return key, warnings


def _arrays(*arrays: Iterable[float]) -> bytes:
    out = []
    for a in arrays:
        values = [float(x) for x in a]
        out.append(struct.pack(f"<I{len(values)}d", len(values), *values))
    return b"".join(out)


def _text(s: str) -> bytes:
    b = s.encode("utf-8")
    return struct.pack("<I", len(b)) + b


def packet_mac(key: bytes, role: str, seq: int, send_ns: int, position: Sequence[float],
               velocity: Sequence[float], acceleration: Sequence[float], torque: Sequence[float]) -> str:
    """The hex HMAC-SHA256 of a teleop packet's content (see the module doc)."""
    msg = _PACKET + _text(role) + struct.pack("<Qq", int(seq), int(send_ns)) + _arrays(
        position, velocity, acceleration, torque)
    return hmac.new(key, msg, hashlib.sha256).hexdigest()


def verify_packet(key: bytes, mac: str, role: str, seq: int, send_ns: int, position, velocity,
                  acceleration, torque) -> bool:
    """True if ``mac`` is the packet's code under ``key`` (compared in constant time)."""
    want = packet_mac(key, role, seq, send_ns, position, velocity, acceleration, torque)
    return hmac.compare_digest(want, str(mac))


def command_tag(key: bytes, role: str, stamp_ns: int, names: Sequence[str], effort: Sequence[float]) -> str:
    """``hmac-sha256:<hex>`` for a torque command to the ``role`` device (its frame_id)."""
    msg = _COMMAND + _text(role) + struct.pack("<qI", int(stamp_ns), len(names)) + b"".join(
        _text(n) for n in names) + _arrays(effort)
    return COMMAND_TAG_PREFIX + hmac.new(key, msg, hashlib.sha256).hexdigest()


def verify_command(key: bytes, frame_id: str, role: str, stamp_ns: int, names, effort) -> str | None:
    """None if ``frame_id`` is the command's tag under ``key``, else why not ("unsigned" or "bad
    code")."""
    if not str(frame_id).startswith(COMMAND_TAG_PREFIX):
        return "unsigned"
    want = command_tag(key, role, stamp_ns, list(names), effort)
    return None if hmac.compare_digest(want, str(frame_id)) else "bad code"


def ready_mac(key: bytes, role: str, stamp_ns: int, ready: bool) -> str:
    """The hex code of a device's readiness message."""
    msg = _READY + _text(role) + struct.pack("<q?", int(stamp_ns), bool(ready))
    return hmac.new(key, msg, hashlib.sha256).hexdigest()


def verify_ready(key: bytes, mac: str, role: str, stamp_ns: int, ready: bool) -> bool:
    return hmac.compare_digest(ready_mac(key, role, stamp_ns, ready), str(mac))


def request_mac(key: bytes, service: str, stamp_ns: int) -> str:
    """The hex code of a request to the fully qualified ``service`` at ``stamp_ns``."""
    msg = _REQUEST + _text(service) + struct.pack("<q", int(stamp_ns))
    return hmac.new(key, msg, hashlib.sha256).hexdigest()


def verify_request(key: bytes, mac: str, service: str, stamp_ns: int) -> bool:
    return hmac.compare_digest(request_mac(key, service, stamp_ns), str(mac))


class RequestGuard:
    """Replay and clock checks of signed requests and messages to one receiver: the stamp must be
    newer than the last accepted one and within ``tolerance_s`` of the receiver's wall clock."""

    def __init__(self, tolerance_s: float = 5.0) -> None:
        self.tolerance_ns = int(round(tolerance_s * 1e9))
        self.last_ns: int | None = None

    def problem(self, stamp_ns: int, now_ns: int) -> str | None:
        """Why the stamp is refused, or None (then it is the last accepted one)."""
        if self.last_ns is not None and stamp_ns <= self.last_ns:
            return f"stamp {stamp_ns} ns not newer than the last accepted {self.last_ns} ns (a replay)"
        if abs(stamp_ns - now_ns) > self.tolerance_ns:
            return (f"stamp {stamp_ns} ns is {abs(stamp_ns - now_ns) / 1e9:.3f} s away from this "
                    f"node's wall clock (at most {self.tolerance_ns / 1e9:g} s)")
        self.last_ns = stamp_ns
        return None
