"""Direct little-endian CDR for the graph's own message types, both directions, without rclpy.

One table (:data:`LAYOUTS`) owns the field layout of each type; :func:`encode` (message dict ->
CDR bytes) and :func:`decode` (CDR bytes -> an object with the fields as attributes) both walk it.
They are the fast paths of :class:`~eaob_teleop.bag.BagWriter` and
:func:`~eaob_teleop.replay.session.load_session` (faster than the generic mcap_ros2 serializer /
decoder; Findings);
the generic ones stay the reference and the fallback: any other type, a bag schema that differs
from the table (:func:`layout_matches`), a big-endian payload, or input the fast path does not
take.

The wire format (XCDR1 as rmw and mcap_ros2 write it): a 4-byte encapsulation header
``00 01 00 00`` (CDR_LE), then the fields in .msg order, nested messages (``std_msgs/Header``,
``builtin_interfaces/Time``) inlined, each primitive aligned to its size relative to the end of
that header (float64 / uint64 to 8, int32 / uint32 to 4); a string is a uint32 length that counts
the terminating NUL, the UTF-8 bytes and the NUL; a sequence is a uint32 count and the elements
(so an empty float64 sequence adds no alignment padding after its count).

:func:`encode` gives exactly the bytes of the generic serializer for every input it takes, and it
takes only input it can encode that way, checked cheaply: a ``dict`` whose keys are fields of the
type (a missing field, or None, takes its default 0 / "" / [] / False as in the generic path),
strings as ``str``, integers as int / numpy integers, float64 values and float64[] elements as
Python / numpy reals (NaN and infinities written as they are: the generic path does not check them
either), float64[] as a list, tuple or 1-D float ndarray, bool as bool / numpy bool / int, nested
messages as dicts. For anything else it returns None and the caller runs the generic path, which
coerces what it can (``int(2.0)``, ``str(x)``) or raises its error naming the field (an unknown
field name, a value out of range, a wrong type); a value out of range for its field (a negative
uint64, an int32 ``sec`` beyond 2**31) goes the same way.

The nodes' hot path (raw subscriptions, payloads published as bytes) has its own strict reader
and fixed-layout writers at the end (:func:`decode_joint_state`, :class:`JointStateEncoder`,
:class:`EstimateEncoder`): the reader refuses any payload that is not a whole message of its type
(:class:`MalformedCdrError`), the writers write :func:`encode`'s bytes.

Findings: docs/findings/bag.md#cdr, docs/findings/bag.md#hot-path
"""

from __future__ import annotations

import struct
from typing import Any

import numpy as np

from ..errors import EaobError

__all__ = ["LAYOUTS", "NESTED", "encode", "decode", "fast_encoder", "layout_matches",
           "encode_columns", "dicts_from_columns", "MalformedCdrError", "decode_joint_state",
           "JointStateView", "JointStateEncoder", "EstimateEncoder", "ESTIMATE_VECTORS",
           "EstimateView", "decode_estimate", "decode_clock_ns", "encode_clock", "PacketView", "decode_packet",
           "PacketEncoder", "PACKET_VECTORS", "restamp"]

HEADER = "std_msgs/Header"
TIME = "builtin_interfaces/Time"
_F64S = "float64[]"
_ESTIMATE_VECTORS = ("position", "velocity", "acceleration", "external_torque",
                     "external_torque_derivatives", "friction_torque", "theta", "viscous",
                     "coulomb", "covariance_diagonal", "innovation")

#: full type name -> ((field, field type as the .msg writes it), ...) in .msg order: the top-level
#: types (sensor_msgs / rosgraph_msgs of Jazzy, eaob_teleop_msgs of msg/msg/)
LAYOUTS: dict[str, tuple[tuple[str, str], ...]] = {
    "sensor_msgs/msg/JointState": (("header", HEADER), ("name", "string[]"),
                                   ("position", _F64S), ("velocity", _F64S), ("effort", _F64S)),
    "eaob_teleop_msgs/msg/Estimate": (("header", HEADER), ("estimator", "string"),
                                      ("role", "string"),
                                      *((f, _F64S) for f in _ESTIMATE_VECTORS),
                                      ("nis", "float64"), ("contact", "bool"),
                                      ("healthy", "bool")),
    "eaob_teleop_msgs/msg/TeleopPacket": (("header", HEADER), ("seq", "uint64"),
                                          ("send_stamp", TIME), ("position", _F64S),
                                          ("velocity", _F64S), ("acceleration", _F64S),
                                          ("torque", _F64S), ("mac", "string")),
    "eaob_teleop_msgs/msg/RelayStats": (("header", HEADER), ("direction", "string"),
                                        ("sent", "uint64"), ("delivered", "uint64"),
                                        ("dropped", "uint64"), ("delay_min", "float64"),
                                        ("delay_mean", "float64"), ("delay_max", "float64"),
                                        ("delay_last", "float64")),
    "rosgraph_msgs/msg/Clock": (("clock", TIME),),
}
#: the nested types (checked against a bag's schema like the top-level ones)
NESTED: dict[str, tuple[tuple[str, str], ...]] = {
    HEADER: (("stamp", TIME), ("frame_id", "string")),
    TIME: (("sec", "int32"), ("nanosec", "uint32")),
}

_ENCAPSULATION = b"\x00\x01\x00\x00"             # CDR_LE, no options
_U32 = struct.Struct("<I").pack
_TIME = struct.Struct("<iI").pack
_Q = struct.Struct("<Q").pack
_D = struct.Struct("<d").pack
_PAD = tuple(b"\x00" * n for n in range(8))
_ZERO_TIME = b"\x00" * 8
_F64_FORMATS: dict[tuple[int, int, int], struct.Struct] = {}  # (pad, pad8, k) -> count + values
_KEYS = {t: frozenset(f for f, _ in fields) for t, fields in (*LAYOUTS.items(), *NESTED.items())}
_HEADER_KEYS, _TIME_KEYS = _KEYS[HEADER], _KEYS[TIME]
_INTS = frozenset({int, bool, np.int8, np.int16, np.int32, np.int64, np.uint8, np.uint16,
                   np.uint32, np.uint64})
#: what the generic path turns into the same double (float(x) after numpy's tolist())
_REALS = _INTS | {float, np.float16, np.float32, np.float64, np.bool_}
_BOOLS = frozenset({bool, np.bool_, int})


class _NotFast(Exception):
    """Input the fast encoder does not take (the generic path handles or refuses it)."""


#: what encoding input the fast path does not take raises (the struct / str errors included)
_REFUSED = (_NotFast, struct.error, OverflowError, TypeError, ValueError, UnicodeError)


# -------------------------------------------------------------------------------------- encode

def _time(v: Any) -> bytes:
    """builtin_interfaces/Time (the caller has aligned to 4)."""
    if not v:                                   # None or {}: the generic path's default
        return _ZERO_TIME
    if type(v) is not dict or not _TIME_KEYS.issuperset(v):
        raise _NotFast
    sec, nanosec = v.get("sec"), v.get("nanosec")
    if sec is None:
        sec = 0
    elif type(sec) not in _INTS:
        raise _NotFast
    if nanosec is None:
        nanosec = 0
    elif type(nanosec) not in _INTS:
        raise _NotFast
    return _TIME(sec, nanosec)                  # struct.error when out of int32 / uint32 range


def _string(o: int, v: Any) -> bytes:
    """Alignment, uint32 length incl. NUL, UTF-8, NUL."""
    if v is None:
        v = ""
    elif type(v) is not str:
        raise _NotFast
    b = v.encode("utf-8")                       # UnicodeEncodeError (lone surrogates): generic
    return _PAD[-o % 4] + _U32(len(b) + 1) + b + b"\x00"


def _strings(o: int, v: Any) -> bytes:
    if v is None:
        v = ()
    elif type(v) is not list and type(v) is not tuple:
        raise _NotFast
    parts = [_PAD[-o % 4], _U32(len(v))]
    o += -o % 4 + 4
    for s in v:
        b = _string(o, s)
        parts.append(b)
        o += len(b)
    return b"".join(parts)


def _f64s(o: int, v: Any) -> bytes:
    """Alignment, uint32 count, (alignment to 8,) the float64 elements: one struct call."""
    tv = type(v)
    if tv is list or tv is tuple:
        k = len(v)
        if k and not _REALS.issuperset(map(type, v)):
            raise _NotFast
    elif v is None:
        v, k = (), 0
    elif tv is np.ndarray and v.ndim == 1 and v.dtype.kind == "f" and v.dtype.itemsize <= 8:
        k = v.shape[0]
    else:
        raise _NotFast
    pad = -o % 4
    pad8 = -(o + pad + 4) % 8 if k else 0
    s = _F64_FORMATS.get((pad, pad8, k))
    if s is None:
        s = _F64_FORMATS[(pad, pad8, k)] = struct.Struct(f"<{pad}xI{pad8}x{k}d")
    if tv is np.ndarray:                        # the count by struct, the values as numpy's
        return s.pack(k, *v.tolist()) if k < 8 else (
            _PAD[pad] + _U32(k) + _PAD[pad8] + v.astype("<f8", copy=False).tobytes())
    return s.pack(k, *v)


def _encode(fields: tuple[tuple[str, str], ...], keys: frozenset, msg: Any) -> bytes:
    if type(msg) is not dict or not keys.issuperset(msg):
        raise _NotFast
    parts = [_ENCAPSULATION]
    o = 0                                       # offset after the encapsulation header
    for name, kind in fields:
        v = msg.get(name)
        if kind == _F64S:
            b = _f64s(o, v)
        elif kind == HEADER:
            if not v:
                v = {}
            elif type(v) is not dict or not _HEADER_KEYS.issuperset(v):
                raise _NotFast
            pad = -o % 4                         # Time is 8 bytes: frame_id stays 4-aligned
            b = _PAD[pad] + _time(v.get("stamp")) + _string(0, v.get("frame_id"))
        elif kind == "string":
            b = _string(o, v)
        elif kind == "float64":
            if v is None:
                v = 0.0
            elif type(v) not in _REALS:
                raise _NotFast
            b = _PAD[-o % 8] + _D(v)
        elif kind == "uint64":
            if v is None:
                v = 0
            elif type(v) not in _INTS:
                raise _NotFast
            b = _PAD[-o % 8] + _Q(v)            # struct.error when negative / >= 2**64
        elif kind == "bool":
            if v is not None and type(v) not in _BOOLS:
                raise _NotFast
            b = b"\x01" if v else b"\x00"
        elif kind == TIME:
            b = _PAD[-o % 4] + _time(v)
        else:                                   # string[]
            b = _strings(o, v)
        parts.append(b)
        o += len(b)
    return b"".join(parts)


def encode(type_name: str, msg: Any) -> bytes | None:
    """The CDR bytes (with the encapsulation header) of a message dict of a :data:`LAYOUTS`
    type, byte for byte what the generic serializer writes; None when the type is not in the
    table or the input is not one the fast path takes (see the module docstring)."""
    fields = LAYOUTS.get(type_name)
    if fields is None:
        return None
    try:
        return _encode(fields, _KEYS[type_name], msg)
    except _REFUSED:
        return None


def fast_encoder(type_name: str, definition: str | None = None):
    """``msg -> bytes | None`` for a :data:`LAYOUTS` type (see :func:`encode`), or None when the
    type is not in the table or ``definition`` (the ros2msg schema text the bag stores) lays it
    out otherwise."""
    if type_name not in LAYOUTS or (definition is not None
                                    and not layout_matches(type_name, definition)):
        return None
    fields, keys = LAYOUTS[type_name], _KEYS[type_name]

    def fast(msg: Any) -> bytes | None:
        try:
            return _encode(fields, keys, msg)
        except _REFUSED:
            return None

    return fast


def layout_matches(type_name: str, definition: str) -> bool:
    """Whether a ros2msg schema text (the type and its dependencies, as rosbag2 stores it)
    defines ``type_name`` and the nested types it uses exactly as :data:`LAYOUTS` / :data:`NESTED`
    do (field names and types, no default values)."""
    from mcap_ros2._dynamic import _for_each_msgdef

    fields = LAYOUTS.get(type_name)
    if fields is None:
        return False
    specs: dict[str, Any] = {}                  # "pkg/Type" -> parsed spec
    try:
        _for_each_msgdef(type_name, definition,
                         lambda _name, short, spec: specs.__setitem__(short, spec))
    except Exception:  # noqa: BLE001 - a schema the parser refuses is not the table's
        return False
    pkg, _, rest = type_name.partition("/")
    want = {f"{pkg}/{rest.rpartition('/')[2]}": fields}
    kinds = {kind for _, kind in fields}
    for nested in (HEADER, TIME):               # a Header holds a Time
        if nested in kinds or (nested == TIME and HEADER in kinds):
            want[nested] = NESTED[nested]
    for short, expected in want.items():
        spec = specs.get(short)
        if spec is None or any(f.default_value is not None for f in spec.fields) or tuple(
                (f.name, str(f.type)) for f in spec.fields) != expected:
            return False
    return True


# ------------------------------------------------------------------------------ columns (batch)
#
# A topic of an offline run is ``count`` messages of one type whose strings and array lengths
# are the same in every message: its CDR layout is then fixed, so the whole topic encodes as one
# (count, size) byte matrix filled a field at a time by numpy.

_SCALAR_DTYPES = {"uint64": "<u8", "float64": "<f8", "bool": "u1"}


def _column_spec(type_name: str, count: int, columns: dict[str, Any]) -> list[tuple]:
    """Check ``columns`` against the layout: ``[(field, kind, "const" | "rows", value), ...]``
    in .msg order, with a Header as ``header.stamp`` / ``header.frame_id``. Per-message values
    are arrays with ``count`` rows; times are integer ns (a (count,) array or one int).

    Raises:
        ValueError: naming the field (unknown, missing a row, wrong type, out of range).
    """
    fields = LAYOUTS.get(type_name)
    if fields is None:
        raise ValueError(f"no column layout for {type_name!r} (known: {sorted(LAYOUTS)})")
    flat: list[tuple[str, str]] = []
    for name, kind in fields:
        flat.extend(((f"{name}.stamp", TIME), (f"{name}.frame_id", "string"))
                    if kind == HEADER else ((name, kind),))
    known = {f for f, _ in flat}
    unknown = [k for k in columns if k not in known]
    if unknown:
        raise ValueError(f"{type_name}: no field {unknown[0]!r} (fields: {sorted(known)})")
    spec = []
    for name, kind in flat:
        v = columns.get(name)
        where = f"{type_name}.{name}"
        if kind in ("string", "string[]"):
            v = "" if v is None and kind == "string" else [] if v is None else v
            ok = isinstance(v, str) if kind == "string" else (
                isinstance(v, (list, tuple)) and all(isinstance(x, str) for x in v))
            if not ok:
                raise ValueError(f"{where}: expected the same {kind} for every message "
                                 f"(got {v!r:.80})")
            spec.append((name, kind, "const", v))
            continue
        per_row = 2 if kind == _F64S else 1
        a = np.asarray(0 if v is None else v)
        if kind == _F64S and v is None:
            a = np.zeros(0)
        if a.ndim == per_row and a.shape[0] == count:
            mode = "rows"
        elif a.ndim == per_row - 1:
            mode = "const"
        else:
            raise ValueError(f"{where}: expected {count} rows or one value for every message "
                             f"(got shape {a.shape})")
        if kind == TIME or kind == "uint64":
            if a.dtype.kind not in "iu":
                raise ValueError(f"{where}: expected integers{' (ns)' if kind == TIME else ''} "
                                 f"(got {a.dtype})")
            if kind == "uint64" and a.size and (a.min() < 0):
                raise ValueError(f"{where}: uint64 must be >= 0 (got {a.min()})")
            if kind == TIME and a.size:
                a = a.astype(np.int64)
                sec = a // 1_000_000_000
                if sec.min() < -2**31 or sec.max() >= 2**31:
                    raise ValueError(f"{where}: stamp beyond the int32 seconds of "
                                     f"builtin_interfaces/Time")
        elif a.dtype.kind not in "fiub":
            raise ValueError(f"{where}: expected numbers (got {a.dtype})")
        spec.append((name, kind, mode, a))
    return spec


def encode_columns(type_name: str, count: int, columns: dict[str, Any]) -> list[bytes]:
    """``count`` messages of a :data:`LAYOUTS` type as CDR payloads, byte for byte what
    :func:`encode` (and the generic serializer) writes for the same messages.

    Args:
        type_name: e.g. ``"sensor_msgs/msg/JointState"``.
        count: the number of messages.
        columns: field -> value; a nested Header as ``"header.stamp"`` and ``"header.frame_id"``;
            a Time (``header.stamp``, ``send_stamp``, ``clock``) as integer ns; strings and
            string[] the same for every message; numbers / float64[] either one value for every
            message or an array with ``count`` rows ((count,) for a scalar field, (count, k)
            for a float64[] field). A missing field takes its default (0, "", [], False).

    Raises:
        ValueError: a column that does not fit its field (named).
    """
    pieces: list[tuple[int, Any]] = [(0, _ENCAPSULATION)]
    o = 0                                       # offset after the encapsulation header

    def put(b: Any, size: int) -> None:
        nonlocal o
        pieces.append((4 + o, b))
        o += size

    def pad(n: int) -> None:
        if -o % n:
            put(_PAD[-o % n], -o % n)

    for _name, kind, mode, v in _column_spec(type_name, count, columns):
        if kind == "string":
            b = _string(o, v)
            put(b, len(b))
        elif kind == "string[]":
            b = _strings(o, list(v))
            put(b, len(b))
        elif kind == _F64S:
            k = v.shape[-1]
            pad(4)
            put(_U32(k), 4)
            if k:
                pad(8)
                rows = np.broadcast_to(v, (count, k)) if mode == "const" else v
                put(np.ascontiguousarray(rows, dtype="<f8").view(np.uint8), 8 * k)
        elif kind == TIME:
            pad(4)
            t = np.empty(count if mode == "rows" else 1, dtype=[("s", "<i4"), ("n", "<u4")])
            t["s"], t["n"] = np.divmod(v.astype(np.int64), 1_000_000_000)
            put(t.view(np.uint8).reshape(len(t), 8), 8)
        else:                                   # uint64, float64, bool
            size = 1 if kind == "bool" else 8
            pad(size)
            vals = (v != 0) if kind == "bool" else v
            put(np.ascontiguousarray(np.atleast_1d(vals).astype(_SCALAR_DTYPES[kind]))
                .view(np.uint8).reshape(-1, size), size)
    size = 4 + o
    out = np.empty((count, size), dtype=np.uint8)
    for off, b in pieces:
        if isinstance(b, bytes):
            out[:, off:off + len(b)] = np.frombuffer(b, dtype=np.uint8)
        else:
            out[:, off:off + b.shape[1]] = b
    blob = out.tobytes()
    return [blob[i:i + size] for i in range(0, count * size, size)]


def dicts_from_columns(type_name: str, count: int, columns: dict[str, Any]) -> list[dict]:
    """The same ``count`` messages as :func:`encode_columns`, as message dicts (floats, ints,
    bools as Python values; a Time as ``{"sec", "nanosec"}``)."""
    out: list[dict] = [{} for _ in range(count)]
    for name, kind, mode, v in _column_spec(type_name, count, columns):
        if kind == TIME:
            sec, nsec = np.divmod(np.broadcast_to(v.astype(np.int64), (count,)), 1_000_000_000)
            vals = [{"sec": s, "nanosec": n} for s, n in zip(sec.tolist(), nsec.tolist())]
        elif kind == "string" or kind == "string[]":
            vals = [v if kind == "string" else list(v) for _ in range(count)]
        else:
            a = (v != 0) if kind == "bool" else v if kind == "uint64" else v.astype(float)
            vals = (np.broadcast_to(a, (count, *a.shape)) if mode == "const" else a).tolist()
        head, _, sub = name.partition(".")
        for d, x in zip(out, vals):
            if sub:
                d.setdefault(head, {})[sub] = x
            else:
                d[head] = x
    return out


# -------------------------------------------------------------------------------------- decode

class _Stamp:
    __slots__ = ("sec", "nanosec")

    def __init__(self, sec: int, nanosec: int) -> None:
        self.sec, self.nanosec = sec, nanosec


class _Msg:
    """A decoded message: attributes as the mcap_ros2 objects have them (``header.stamp``)."""

    def __init__(self, **kw) -> None:
        self.__dict__.update(kw)


def decode(type_name: str, data: bytes) -> _Msg | None:
    """Decode one CDR payload of a :data:`LAYOUTS` type (float64[] as tuples, Time as an object
    with ``sec`` / ``nanosec``), or None (another type, big-endian, or a payload this reader
    does not parse: the caller falls back to the generic decoder)."""
    fields = LAYOUTS.get(type_name)
    if fields is None or len(data) < 4 or data[1] != 1:    # encapsulation CDR_LE only
        return None
    unpack = struct.unpack_from

    def al(o: int, n: int) -> int:              # alignment is relative to the payload start
        return o + (-(o - 4)) % n

    def string(o: int) -> tuple[str, int]:
        o = al(o, 4)
        (k,) = unpack("<I", data, o)
        return data[o + 4:o + 4 + max(k - 1, 0)].decode("utf-8", "replace"), o + 4 + k

    o = 4
    out: dict[str, Any] = {}
    try:
        for name, kind in fields:
            if kind == _F64S:
                o = al(o, 4)
                (k,) = unpack("<I", data, o)
                o += 4
                if k:
                    o = al(o, 8)
                    out[name] = unpack(f"<{k}d", data, o)
                    o += 8 * k
                else:
                    out[name] = ()
            elif kind == HEADER or kind == TIME:
                o = al(o, 4)
                stamp = _Stamp(*unpack("<iI", data, o))
                o += 8
                if kind == TIME:
                    out[name] = stamp
                else:
                    frame_id, o = string(o)
                    out[name] = _Msg(stamp=stamp, frame_id=frame_id)
            elif kind == "string":
                out[name], o = string(o)
            elif kind == "string[]":
                o = al(o, 4)
                (k,) = unpack("<I", data, o)
                o += 4
                names = []
                for _ in range(k):
                    v, o = string(o)
                    names.append(v)
                out[name] = names
            elif kind == "uint64":
                o = al(o, 8)
                (out[name],) = unpack("<Q", data, o)
                o += 8
            elif kind == "float64":
                o = al(o, 8)
                (out[name],) = unpack("<d", data, o)
                o += 8
            else:                               # bool
                out[name] = data[o] != 0
                o += 1
    except (struct.error, IndexError):
        return None
    if o > len(data):
        return None
    return _Msg(**out)


# ----------------------------------------------------------------- hot path of the nodes (raw)
#
# What a node on serialized messages needs: a strict decoder of a payload a subscription took
# raw (anything on the topic, a stranger's included, must be refused with a reason, never
# raise anything else) and encoders of the messages a node publishes as bytes, one struct call
# per message. The bytes are :func:`encode`'s (zero padding); rclpy's own serializer on this
# host writes the same bytes except the alignment padding, which Fast-CDR leaves as it found
# it in memory (docs/findings/bag.md#hot-path), so no reader looks at those bytes.


class MalformedCdrError(EaobError, ValueError):
    """A payload that is not a CDR_LE message of the expected type: the reason in words."""


class Stamp:
    """builtin_interfaces/Time as decoded: ``sec``, ``nanosec``."""

    __slots__ = ("sec", "nanosec")

    def __init__(self, sec: int, nanosec: int) -> None:
        self.sec, self.nanosec = sec, nanosec


class Header:
    """std_msgs/Header as decoded: ``stamp`` (:class:`Stamp`), ``frame_id``."""

    __slots__ = ("stamp", "frame_id")

    def __init__(self, stamp: Stamp, frame_id: str) -> None:
        self.stamp, self.frame_id = stamp, frame_id


class JointStateView:
    """sensor_msgs/JointState as decoded: ``header``, ``name`` (list of str), ``position``,
    ``velocity``, ``effort`` (tuples of float)."""

    __slots__ = ("header", "name", "position", "velocity", "effort")

    def __init__(self, header: Header, name: list, position: tuple, velocity: tuple,
                 effort: tuple) -> None:
        self.header, self.name = header, name
        self.position, self.velocity, self.effort = position, velocity, effort


_HEAD = struct.Struct("<iII")                    # stamp sec, nanosec, frame_id length
_U32_AT = struct.Struct("<I").unpack_from
_F64_UNPACK: dict[int, Any] = {}                 # k -> Struct("<kd").unpack_from


def _f64_unpack(k: int):
    f = _F64_UNPACK.get(k)
    if f is None:
        if len(_F64_UNPACK) > 256:               # a stranger's many lengths: bounded
            _F64_UNPACK.clear()
        f = _F64_UNPACK[k] = struct.Struct(f"<{k}d").unpack_from
    return f


def _string_at(data: bytes, o: int, k: int, what: str) -> str:
    """The string of ``k`` bytes (its NUL included) at ``o``, as rclpy's message classes give
    it: the bytes up to the first NUL, UTF-8 with invalid bytes replaced."""
    if k == 0 or o + k > len(data):
        raise MalformedCdrError(f"{what}: {'no terminating NUL' if k == 0 else 'truncated'} "
                                f"(length {k} at byte {o} of {len(data)})")
    if data[o + k - 1] != 0:
        raise MalformedCdrError(f"{what}: no terminating NUL (length {k} at byte {o})")
    b = data[o:o + k - 1]
    if 0 in b:                                   # rclpy reads up to the first NUL
        b = b[:b.index(0)]
    return b.decode("utf-8", "replace")


def _check_cdr_le(data: bytes, size: int, what: str) -> None:
    """Refuse a payload shorter than ``size`` bytes or not CDR_LE-encapsulated."""
    if len(data) < size:
        raise MalformedCdrError(f"{len(data)} bytes: shorter than {what}")
    if data[0] != 0 or data[1] != 1:
        raise MalformedCdrError(f"encapsulation {bytes(data[:2]).hex()}: expected 0001 (CDR_LE)")


def _open_payload(data: bytes, what: str) -> tuple[int, int, str, int]:
    """The checked start of a payload whose message begins with a std_msgs/Header: (sec,
    nanosec, frame_id, the offset after it); refused as the decoders below say."""
    _check_cdr_le(data, 16, what)
    sec, nanosec, k = _HEAD.unpack_from(data, 4)
    return sec, nanosec, _string_at(data, 16, k, "header.frame_id"), 16 + k


def _f64s_at(data: bytes, o: int, names, out: list) -> int:
    """The consecutive float64[] fields ``names`` from payload offset ``o`` appended to ``out``
    (tuples; () when empty); returns the offset after them. A count past the end is refused."""
    n = len(data)
    for what in names:
        o += -o % 4
        (k,) = _U32_AT(data, o)
        o += 4
        if k == 0:
            out.append(())
            continue
        o += (4 - o) % 8                         # float64: 8-aligned relative to byte 4
        if k > (n - o) // 8:
            raise MalformedCdrError(f"{what}: {k} values do not fit in {n - o} bytes")
        out.append(_f64_unpack(k)(data, o))
        o += 8 * k
    return o


def decode_joint_state(data: bytes) -> JointStateView:
    """One sensor_msgs/JointState payload (a raw subscription's ``bytes``) decoded.

    Refused with :class:`MalformedCdrError` (the reason in words; no other exception): an
    encapsulation other than CDR_LE (big-endian, XCDR2, garbage), a payload that ends before the
    message does (a count or a string length running past it included), a string without its
    terminating NUL. Bytes after the message are ignored, as Fast-CDR's reader ignores them
    (``rclpy.serialization.serialize_message`` here returns some after the message). Strings
    read as rclpy's messages read them (up to the first NUL, invalid UTF-8 replaced); float64
    values as they are (NaN / inf included: the node's gates judge them)."""
    n = len(data)
    sec, nanosec, frame_id, o = _open_payload(data, "a JointState")
    try:
        o += -o % 4                              # 4 | offset 4 of the payload's start
        (count,) = _U32_AT(data, o)
        o += 4
        if count > (n - o) // 5:                 # every string takes >= 5 bytes
            raise MalformedCdrError(f"name: {count} strings do not fit in {n - o} bytes")
        names = []
        for i in range(count):
            o += -o % 4
            (k,) = _U32_AT(data, o)
            names.append(_string_at(data, o + 4, k, f"name[{i}]"))
            o += 4 + k
        arrays: list = []
        o = _f64s_at(data, o, ("position", "velocity", "effort"), arrays)
    except struct.error as exc:                  # a count or length cut off by the end
        raise MalformedCdrError(f"truncated after byte {o} of {n}: {exc}") from None
    return JointStateView(Header(Stamp(sec, nanosec), frame_id), names, *arrays)


_STAMP = struct.Struct("<iI")                   # builtin_interfaces/Time: sec, nanosec


def decode_clock_ns(data: bytes) -> int:
    """One rosgraph_msgs/Clock payload's time in ns (``sec * 10**9 + nanosec``), refused as
    :func:`decode_joint_state` refuses (:class:`MalformedCdrError`: not CDR_LE, shorter than the
    message; bytes after it ignored)."""
    _check_cdr_le(data, 12, "a Clock")
    sec, nanosec = _STAMP.unpack_from(data, 4)
    return sec * 1_000_000_000 + nanosec


def encode_clock(t_ns: int) -> bytes:
    """One rosgraph_msgs/Clock payload for ``t_ns`` ns (>= 0: sec = t_ns // 10**9, as rclpy's
    Time.to_msg); ``struct.error`` past int32 seconds."""
    sec, nanosec = divmod(int(t_ns), 1_000_000_000)
    return _ENCAPSULATION + _STAMP.pack(sec, nanosec)


class EstimateView:
    """eaob_teleop_msgs/Estimate as decoded: ``header``, ``estimator``, ``role``, the float64[]
    fields of :data:`ESTIMATE_VECTORS` (tuples of float), ``nis``, ``contact``, ``healthy``."""

    __slots__ = ("header", "estimator", "role", *_ESTIMATE_VECTORS, "nis", "contact", "healthy")

    def __init__(self, header: Header, estimator: str, role: str, vectors, nis: float,
                 contact: bool, healthy: bool) -> None:
        self.header, self.estimator, self.role = header, estimator, role
        for name, v in zip(_ESTIMATE_VECTORS, vectors):
            setattr(self, name, v)
        self.nis, self.contact, self.healthy = nis, contact, healthy


_F64_AT = struct.Struct("<d").unpack_from


def decode_estimate(data: bytes) -> EstimateView:
    """One eaob_teleop_msgs/Estimate payload (a raw subscription's ``bytes``) decoded, refused
    as :func:`decode_joint_state` refuses (:class:`MalformedCdrError` with the reason: not
    CDR_LE, truncated, a count or string length past the end, a string without its NUL); the
    two bools read as rclpy reads them (any nonzero byte is true)."""
    n = len(data)
    sec, nanosec, frame_id, o = _open_payload(data, "an Estimate")
    try:
        texts = []
        for what in ("estimator", "role"):
            o += -o % 4
            (k,) = _U32_AT(data, o)
            texts.append(_string_at(data, o + 4, k, what))
            o += 4 + k
        vectors: list = []
        o = _f64s_at(data, o, _ESTIMATE_VECTORS, vectors)
        o += (4 - o) % 8
        (nis,) = _F64_AT(data, o)
        o += 8
        if o + 2 > n:
            raise MalformedCdrError(f"contact, healthy: truncated at byte {o} of {n}")
        contact, healthy = data[o] != 0, data[o + 1] != 0
    except struct.error as exc:                  # a count or length cut off by the end
        raise MalformedCdrError(f"truncated after byte {o} of {n}: {exc}") from None
    return EstimateView(Header(Stamp(sec, nanosec), frame_id), texts[0], texts[1], vectors, nis,
                        contact, healthy)


#: eaob_teleop_msgs/TeleopPacket's float64[] fields in .msg order
PACKET_VECTORS = ("position", "velocity", "acceleration", "torque")
_SEQ_STAMP = struct.Struct("<QiI")               # seq, send_stamp sec, nanosec


class PacketView:
    """eaob_teleop_msgs/TeleopPacket as decoded: ``header``, ``seq``, ``send_stamp``
    (:class:`Stamp`), the float64[] fields of :data:`PACKET_VECTORS` (tuples of float), ``mac``."""

    __slots__ = ("header", "seq", "send_stamp", *PACKET_VECTORS, "mac")

    def __init__(self, header: Header, seq: int, send_stamp: Stamp, vectors, mac: str) -> None:
        self.header, self.seq, self.send_stamp = header, seq, send_stamp
        self.position, self.velocity, self.acceleration, self.torque = vectors
        self.mac = mac


def decode_packet(data: bytes) -> PacketView:
    """One eaob_teleop_msgs/TeleopPacket payload (a raw subscription's ``bytes``) decoded,
    refused as :func:`decode_joint_state` refuses (:class:`MalformedCdrError` with the reason:
    not CDR_LE, truncated, a count or string length past the end, a string without its NUL)."""
    n = len(data)
    sec, nanosec, frame_id, o = _open_payload(data, "a TeleopPacket")
    try:
        o += (4 - o) % 8
        seq, ssec, snsec = _SEQ_STAMP.unpack_from(data, o)
        o += 16
        vectors: list = []
        o = _f64s_at(data, o, PACKET_VECTORS, vectors)
        o += -o % 4
        (k,) = _U32_AT(data, o)
        mac = _string_at(data, o + 4, k, "mac")
    except struct.error as exc:                  # a count or length cut off by the end
        raise MalformedCdrError(f"truncated after byte {o} of {n}: {exc}") from None
    return PacketView(Header(Stamp(sec, nanosec), frame_id), seq, Stamp(ssec, snsec), vectors, mac)


def restamp(data: bytes, sec: int, nanosec: int) -> bytes:
    """A payload whose message begins with a std_msgs/Header, with ``header.stamp`` replaced
    (every other byte as it was). ``struct.error`` for a stamp int32 / uint32 cannot hold."""
    return data[:4] + _STAMP.pack(sec, nanosec) + data[12:]


class PacketEncoder:
    """eaob_teleop_msgs/TeleopPacket payloads, as :func:`encode` writes them (zero padding):
    ``encode(sec, nanosec, frame_id, seq, send_sec, send_nanosec, vectors, mac) -> bytes``,
    ``vectors`` the four float64[] fields in :data:`PACKET_VECTORS` order (sequences of reals),
    ``seq`` a uint64, ``mac`` a str. One ``struct`` call per message."""

    def __init__(self) -> None:
        self._packer = _Packer()

    @staticmethod
    def _format(lf: int, lengths: tuple, lm: int) -> str:
        o = 8 + 4 + lf + 1
        fmt = [f"<4siII{lf + 1}s{-o % 8}xQiI"]
        o += -o % 8 + 16
        tail, o = _f64s_format(o, lengths)
        return "".join(fmt) + tail + f"{-o % 4}xI{lm + 1}s"

    def encode(self, sec: int, nanosec: int, frame_id: str, seq: int, send_sec: int,
               send_nanosec: int, vectors, mac: str = "") -> bytes:
        if len(vectors) != len(PACKET_VECTORS):
            raise ValueError(f"vectors: expected {len(PACKET_VECTORS)} sequences, got {len(vectors)}")
        fb, mb = frame_id.encode("utf-8"), mac.encode("utf-8")
        lengths = tuple(map(len, vectors))
        s = self._packer.get((len(fb), lengths, len(mb)),
                             lambda: self._format(len(fb), lengths, len(mb)))
        args = [_ENCAPSULATION, sec, nanosec, len(fb) + 1, fb, seq, send_sec, send_nanosec]
        for v in vectors:
            args.append(len(v))
            args.extend(v)
        args += (len(mb) + 1, mb)
        return s.pack(*args)


def _string_block(s: str) -> bytes:
    b = s.encode("utf-8")
    return _U32(len(b) + 1) + b + b"\x00"


class _Packer:
    """One ``struct.Struct`` per layout key (the lengths that move the alignment), built on first
    use and kept (bounded: cleared past 64 keys)."""

    def __init__(self) -> None:
        self._cache: dict[tuple, struct.Struct] = {}

    def get(self, key: tuple, build) -> struct.Struct:
        s = self._cache.get(key)
        if s is None:
            if len(self._cache) > 64:
                self._cache.clear()
            s = self._cache[key] = struct.Struct(build())
        return s


def _f64s_format(o: int, lengths) -> tuple[str, int]:
    """The struct format of consecutive float64[] fields of ``lengths`` starting at payload offset
    ``o`` (alignment to 4, count, alignment to 8 when not empty, values), and the offset after."""
    fmt = []
    for k in lengths:
        fmt.append(f"{-o % 4}xI")
        o += -o % 4 + 4
        if k:
            fmt.append(f"{-o % 8}x{k}d")
            o += -o % 8 + 8 * k
    return "".join(fmt), o


class JointStateEncoder:
    """sensor_msgs/JointState payloads with a fixed ``name`` list, as :func:`encode` writes them
    (zero padding): ``encode(sec, nanosec, frame_id, position, velocity, effort) -> bytes``.

    ``sec`` / ``nanosec``: the header stamp (int32 / uint32, else ``struct.error``); ``frame_id``
    a str; the three arrays any sequences of reals (lists, tuples; empty = absent). One
    ``struct`` call per message; the layout is built once per (frame_id length, array lengths)."""

    def __init__(self, names=()) -> None:
        names = list(names)
        if any(type(s) is not str for s in names):
            raise TypeError(f"names: expected strings, got {names!r}")
        self.names = tuple(names)
        self._names = {}                         # payload offset % 4 -> the string[] bytes
        for start in range(4):
            parts, o = [_PAD[-start % 4], _U32(len(names))], start + -start % 4 + 4
            for s in names:
                b = _PAD[-o % 4] + _string_block(s)
                parts.append(b)
                o += len(b)
            self._names[start] = b"".join(parts)
        self._packer = _Packer()

    def _format(self, lf: int, kp: int, kv: int, ke: int) -> str:
        o = 8 + 4 + lf + 1                       # after stamp, frame_id
        names = self._names[o % 4]
        tail, _ = _f64s_format(o + len(names), (kp, kv, ke))
        return f"<4siII{lf + 1}s{len(names)}s{tail}"

    def encode(self, sec: int, nanosec: int, frame_id: str, position=(), velocity=(),
               effort=()) -> bytes:
        fb = frame_id.encode("utf-8")
        lf, kp, kv, ke = len(fb), len(position), len(velocity), len(effort)
        s = self._packer.get((lf, kp, kv, ke), lambda: self._format(lf, kp, kv, ke))
        o = (8 + 4 + lf + 1) % 4
        return s.pack(_ENCAPSULATION, sec, nanosec, lf + 1, fb, self._names[o], kp, *position,
                      kv, *velocity, ke, *effort)


#: eaob_teleop_msgs/Estimate's float64[] fields in .msg order (:meth:`EstimateEncoder.encode`)
ESTIMATE_VECTORS = _ESTIMATE_VECTORS


class EstimateEncoder:
    """eaob_teleop_msgs/Estimate payloads with fixed ``estimator`` and ``role`` strings, as
    :func:`encode` writes them: ``encode(sec, nanosec, frame_id, vectors, nis, contact, healthy)
    -> bytes``, ``vectors`` the 11 float64[] fields in :data:`ESTIMATE_VECTORS` order (sequences
    of reals), ``nis`` a real, ``contact`` / ``healthy`` bools. One ``struct`` call per message."""

    def __init__(self, estimator: str = "", role: str = "") -> None:
        if type(estimator) is not str or type(role) is not str:
            raise TypeError("estimator, role: expected strings")
        self.estimator, self.role = estimator, role
        self._e, self._r = estimator.encode("utf-8"), role.encode("utf-8")
        self._packer = _Packer()

    def _format(self, lf: int, lengths: tuple) -> str:
        o = 8 + 4 + lf + 1
        fmt = [f"<4siII{lf + 1}s"]
        for b in (self._e, self._r):
            fmt.append(f"{-o % 4}xI{len(b) + 1}s")
            o += -o % 4 + 4 + len(b) + 1
        tail, o = _f64s_format(o, lengths)
        return "".join(fmt) + tail + f"{-o % 8}xd??"

    def encode(self, sec: int, nanosec: int, frame_id: str, vectors, nis: float, contact: bool,
               healthy: bool) -> bytes:
        if len(vectors) != len(ESTIMATE_VECTORS):
            raise ValueError(f"vectors: expected {len(ESTIMATE_VECTORS)} sequences, got {len(vectors)}")
        fb = frame_id.encode("utf-8")
        lengths = tuple(map(len, vectors))
        s = self._packer.get((len(fb), lengths), lambda: self._format(len(fb), lengths))
        args = [_ENCAPSULATION, sec, nanosec, len(fb) + 1, fb, len(self._e) + 1, self._e,
                len(self._r) + 1, self._r]
        for v in vectors:
            args.append(len(v))
            args.extend(v)
        args += (nis, bool(contact), bool(healthy))
        return s.pack(*args)
