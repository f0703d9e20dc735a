"""eaob_teleop.bag.cdr, the nodes' hot path: JointStateEncoder / EstimateEncoder / PacketEncoder,
decode_joint_state / decode_estimate / decode_packet, restamp and the Clock codec against rclpy's
own serializer and the DDS wire.

What "the same message" means here, as measured on this host (docs/findings/bag.md#hot-path):
rclpy's serializer (Fast-CDR) leaves the alignment padding bytes as it found them in memory (a
byte of an earlier message shows up there), and ``serialize_message`` returns a few bytes more
than the message (its buffer's estimated size). So the encoders are checked byte for byte against
``cdr.encode`` (zero padding, itself the generic mcap_ros2 serializer's bytes: test_cdr.py), and
against rclpy on every byte that is not padding: the padding positions come from the independent
layout walk below, not from the code under test; the length against what rclpy puts on the wire
(a raw subscription in this process). ``deserialize_message`` of the encoders' bytes must give the
message back bit for bit (NaN payloads included), and decode_joint_state of rclpy's bytes too.
"""

from __future__ import annotations

import math
import os
import random
import struct
import time

import pytest
import rclpy
from rclpy.serialization import deserialize_message, serialize_message
from sensor_msgs.msg import JointState

from eaob_teleop.bag import cdr
from eaob_teleop_msgs.msg import Estimate, TeleopPacket
from rosgraph_msgs.msg import Clock

JS = "sensor_msgs/msg/JointState"
EST = "eaob_teleop_msgs/msg/Estimate"
PKT = "eaob_teleop_msgs/msg/TeleopPacket"
#: NaN with a sign and a payload, NaN, infinities, -0.0, a subnormal, the largest double
ODD = [struct.unpack("<d", b"\x01\x00\x00\x00\x00\x00\xf8\xff")[0], math.nan, math.inf, -math.inf,
       -0.0, 5e-324, 1.7976931348623157e308]
NAMES = ["", "j", "joint1", "joint_2a", "ü", "日本語", "Δq", "\x7f", "a" * 37]


def _floats(rng: random.Random) -> list[float]:
    return [rng.choice(ODD) if rng.random() < 0.3 else rng.uniform(-1e3, 1e3)
            for _ in range(rng.choice((0, 0, 1, 2, 3, 6)))]


def _frame_id(rng: random.Random) -> str:
    return rng.choice(["", "a", "ab", "abc", "abcd", "world", "ü" * rng.randint(1, 5),
                       "x" * rng.randint(0, 300), "cmd:" + "0123456789abcdef" * 4])


def _stamp(rng: random.Random) -> tuple[int, int]:
    return rng.choice([(0, 0), (2**31 - 1, 2**32 - 1), (-2**31, 0),
                       (rng.randint(-2**31, 2**31 - 1), rng.randint(0, 10**9 - 1))])


def _joint_states(n: int, seed: int = 12):
    rng = random.Random(seed)
    for _ in range(n):
        m = JointState()
        m.header.stamp.sec, m.header.stamp.nanosec = _stamp(rng)
        m.header.frame_id = _frame_id(rng)
        m.name = [rng.choice(NAMES) for _ in range(rng.choice((0, 1, 2, 3)))]
        m.position, m.velocity, m.effort = _floats(rng), _floats(rng), _floats(rng)
        yield m


def _estimates(n: int, seed: int = 13):
    rng = random.Random(seed)
    for _ in range(n):
        m = Estimate()
        m.header.stamp.sec, m.header.stamp.nanosec = _stamp(rng)
        m.header.frame_id = _frame_id(rng)
        m.estimator = rng.choice(["", "ieaob", "rtob", "kfso_dob", "ü"])
        m.role = rng.choice(["", "master", "slave", "arm"])
        for f in cdr.ESTIMATE_VECTORS:
            setattr(m, f, _floats(rng))
        m.nis = rng.choice(ODD + [rng.random()])
        m.contact, m.healthy = rng.random() < 0.5, rng.random() < 0.5
        yield m


def _packets(n: int, seed: int = 14):
    rng = random.Random(seed)
    for _ in range(n):
        m = TeleopPacket()
        m.header.stamp.sec, m.header.stamp.nanosec = _stamp(rng)
        m.header.frame_id = _frame_id(rng)
        m.seq = rng.choice([0, 1, 2**64 - 1, rng.randrange(2**64)])
        m.send_stamp.sec, m.send_stamp.nanosec = _stamp(rng)
        for f in cdr.PACKET_VECTORS:
            setattr(m, f, _floats(rng))
        m.mac = rng.choice(["", "0123456789abcdef" * 4, "ü", "x" * rng.randint(0, 9)])
        yield m


def _js_bytes(m: JointState) -> bytes:
    h = m.header
    return cdr.JointStateEncoder(m.name).encode(h.stamp.sec, h.stamp.nanosec, h.frame_id,
                                                list(m.position), list(m.velocity), list(m.effort))


def _est_bytes(m: Estimate) -> bytes:
    h = m.header
    return cdr.EstimateEncoder(m.estimator, m.role).encode(
        h.stamp.sec, h.stamp.nanosec, h.frame_id, [list(getattr(m, f)) for f in cdr.ESTIMATE_VECTORS],
        m.nis, m.contact, m.healthy)


def _pkt_bytes(m: TeleopPacket) -> bytes:
    h, s = m.header, m.send_stamp
    return cdr.PacketEncoder().encode(h.stamp.sec, h.stamp.nanosec, h.frame_id, m.seq, s.sec,
                                      s.nanosec, [list(getattr(m, f)) for f in cdr.PACKET_VECTORS],
                                      m.mac)


def _js_dict(m: JointState) -> dict:
    h = m.header
    return {"header": {"stamp": {"sec": h.stamp.sec, "nanosec": h.stamp.nanosec}, "frame_id": h.frame_id},
            "name": list(m.name), "position": list(m.position), "velocity": list(m.velocity),
            "effort": list(m.effort)}


def _est_dict(m: Estimate) -> dict:
    h = m.header
    d = {"header": {"stamp": {"sec": h.stamp.sec, "nanosec": h.stamp.nanosec}, "frame_id": h.frame_id},
         "estimator": m.estimator, "role": m.role, "nis": m.nis, "contact": m.contact,
         "healthy": m.healthy}
    d.update({f: list(getattr(m, f)) for f in cdr.ESTIMATE_VECTORS})
    return d


def _pkt_dict(m: TeleopPacket) -> dict:
    h = m.header
    d = {"header": {"stamp": {"sec": h.stamp.sec, "nanosec": h.stamp.nanosec}, "frame_id": h.frame_id},
         "seq": m.seq, "send_stamp": {"sec": m.send_stamp.sec, "nanosec": m.send_stamp.nanosec},
         "mac": m.mac}
    d.update({f: list(getattr(m, f)) for f in cdr.PACKET_VECTORS})
    return d


# -- an independent walk of the XCDR1 layout: which payload bytes are alignment padding --------

class _Walk:
    def __init__(self) -> None:
        self.o, self.pad = 4, set()             # absolute offsets; alignment relative to byte 4

    def align(self, n: int) -> None:
        while (self.o - 4) % n:
            self.pad.add(self.o)
            self.o += 1

    def string(self, s: str) -> None:
        self.align(4)
        self.o += 4 + len(s.encode("utf-8")) + 1

    def f64s(self, v) -> None:
        self.align(4)
        self.o += 4
        if len(v):
            self.align(8)
            self.o += 8 * len(v)


def _padding_js(m: JointState) -> tuple[set, int]:
    w = _Walk()
    w.o += 8                                    # stamp
    w.string(m.header.frame_id)
    w.align(4)
    w.o += 4
    for s in m.name:
        w.string(s)
    for v in (m.position, m.velocity, m.effort):
        w.f64s(v)
    return w.pad, w.o


def _padding_est(m: Estimate) -> tuple[set, int]:
    w = _Walk()
    w.o += 8
    for s in (m.header.frame_id, m.estimator, m.role):
        w.string(s)
    for f in cdr.ESTIMATE_VECTORS:
        w.f64s(getattr(m, f))
    w.align(8)
    w.o += 8 + 2                                # nis, contact, healthy
    return w.pad, w.o


def _padding_pkt(m: TeleopPacket) -> tuple[set, int]:
    w = _Walk()
    w.o += 8
    w.string(m.header.frame_id)
    w.align(8)
    w.o += 8 + 8                                # seq, send_stamp
    for f in cdr.PACKET_VECTORS:
        w.f64s(getattr(m, f))
    w.string(m.mac)
    return w.pad, w.o


def _bits(v) -> list[bytes]:
    return [struct.pack("<d", x) for x in v]


def _same_js(a, b) -> None:
    assert (a.header.stamp.sec, a.header.stamp.nanosec, a.header.frame_id) == \
        (b.header.stamp.sec, b.header.stamp.nanosec, b.header.frame_id)
    assert list(a.name) == list(b.name)
    for f in ("position", "velocity", "effort"):
        assert _bits(getattr(a, f)) == _bits(getattr(b, f)), f


def _same_est(a, b) -> None:
    assert (a.header.stamp.sec, a.header.stamp.nanosec, a.header.frame_id, a.estimator, a.role,
            a.contact, a.healthy) == (b.header.stamp.sec, b.header.stamp.nanosec,
                                      b.header.frame_id, b.estimator, b.role, b.contact, b.healthy)
    assert _bits([a.nis]) == _bits([b.nis])
    for f in cdr.ESTIMATE_VECTORS:
        assert _bits(getattr(a, f)) == _bits(getattr(b, f)), f


def _same_pkt(a, b) -> None:
    assert (a.header.stamp.sec, a.header.stamp.nanosec, a.header.frame_id, a.seq, a.send_stamp.sec,
            a.send_stamp.nanosec, a.mac) == (b.header.stamp.sec, b.header.stamp.nanosec,
                                             b.header.frame_id, b.seq, b.send_stamp.sec,
                                             b.send_stamp.nanosec, b.mac)
    for f in cdr.PACKET_VECTORS:
        assert _bits(getattr(a, f)) == _bits(getattr(b, f)), f


def _same_but_padding(ours: bytes, theirs: bytes, pad: set) -> None:
    assert len(theirs) >= len(ours)
    assert all(ours[i] == 0 for i in pad)
    diff = [i for i in range(len(ours)) if i not in pad and ours[i] != theirs[i]]
    assert diff == [], f"bytes {diff[:8]} differ (ours {ours.hex()}, rclpy {theirs.hex()})"


KINDS = {"JointState": (_joint_states, _js_bytes, _js_dict, _padding_js, _same_js, JointState, JS),
         "Estimate": (_estimates, _est_bytes, _est_dict, _padding_est, _same_est, Estimate, EST),
         "TeleopPacket": (_packets, _pkt_bytes, _pkt_dict, _padding_pkt, _same_pkt, TeleopPacket, PKT)}


@pytest.mark.parametrize("kind", sorted(KINDS))
def test_the_encoders_write_rclpys_message_with_zero_padding(kind):
    gen, mine, ref, walk, same, typ, name = KINDS[kind]
    for m in gen(400):
        ours = mine(m)
        assert ours == cdr.encode(name, ref(m))            # = the generic serializer (test_cdr.py)
        pad, end = walk(m)
        assert len(ours) == end
        _same_but_padding(ours, serialize_message(m), pad)
        same(deserialize_message(ours, typ), m)


DECODERS = {"JointState": (cdr.decode_joint_state, _joint_states, _same_js, "position"),
            "Estimate": (cdr.decode_estimate, _estimates, _same_est, "position"),
            "TeleopPacket": (cdr.decode_packet, _packets, _same_pkt, "torque")}


@pytest.mark.parametrize("kind", sorted(DECODERS))
def test_the_decoders_read_rclpys_bytes_as_rclpy_does(kind):
    decode, gen, same, vector = DECODERS[kind]
    for m in gen(400, seed=21):
        d = decode(serialize_message(m))                     # trailing bytes included
        same(d, m)
        assert type(getattr(d, vector)) is tuple
    if kind == "JointState":
        assert type(d.name) is list
    elif kind == "Estimate":
        assert type(d.healthy) is bool
    else:
        assert type(d.seq) is int


def test_strings_read_as_rclpy_reads_them():
    """An embedded NUL ends the string, invalid UTF-8 is replaced: as rclpy's message classes."""
    enc = cdr.JointStateEncoder(["a"])
    good = enc.encode(1, 2, "abcd", [1.0], [], [])
    for frame in (b"ab\x00d", b"\xff\xfeab", b"\x00\x00\x00\x00", b"\xc3(zz"):
        data = good[:16] + frame + good[20:]
        _same_js(cdr.decode_joint_state(data), deserialize_message(data, JointState))


def _refused(data) -> str:
    with pytest.raises(cdr.MalformedCdrError) as exc:
        cdr.decode_joint_state(data)
    return str(exc.value)


def _fuzz(decode, payloads, rng, garbage_max: int) -> None:
    """``decode`` refuses every truncation of each payload and its big-endian / XCDR2 forms
    with a MalformedCdrError naming the encapsulation, and either decodes or refuses (nothing
    else) the payloads with random bytes flipped and random bytes after a CDR_LE header."""
    for data in payloads:
        for cut in range(len(data)):                        # every truncation
            with pytest.raises(cdr.MalformedCdrError):
                decode(data[:cut])
        for head in (b"\x00\x00", b"\x00\x07"):             # big-endian, XCDR2 / garbage
            with pytest.raises(cdr.MalformedCdrError, match="encapsulation"):
                decode(head + data[2:])
        for _ in range(30):                                 # flipped bytes: decoded or refused
            b = bytearray(data)
            for _ in range(rng.randint(1, 4)):
                b[rng.randrange(4, len(b))] = rng.randrange(256)
            try:
                decode(bytes(b))
            except cdr.MalformedCdrError:
                pass
    for _ in range(2000):                                   # garbage after a CDR_LE header
        try:
            decode(b"\x00\x01\x00\x00" + rng.randbytes(rng.randint(0, garbage_max)))
        except cdr.MalformedCdrError:
            pass


def test_malformed_payloads_are_refused_with_a_reason_and_nothing_else():
    _fuzz(cdr.decode_joint_state, [_js_bytes(m) for m in _joint_states(60, seed=31)], random.Random(5), 200)
    huge = b"\x00\x01\x00\x00" + bytes(8) + struct.pack("<I", 1) + b"\x00" + bytes(3)
    assert "do not fit" in _refused(huge + struct.pack("<I", 2**32 - 1))   # names
    assert "do not fit" in _refused(huge + bytes(4) + struct.pack("<I", 2**31) + bytes(8))
    assert "NUL" in _refused(b"\x00\x01\x00\x00" + bytes(8) + struct.pack("<I", 2) + b"ab" + bytes(16))
    assert "NUL" in _refused(b"\x00\x01\x00\x00" + bytes(8) + struct.pack("<I", 0) + bytes(16))


def test_encoder_input_it_cannot_write_raises():
    enc = cdr.JointStateEncoder(["a"])
    with pytest.raises(struct.error):
        enc.encode(2**31, 0, "", [], [], [])
    with pytest.raises(struct.error):
        enc.encode(0, 0, "", ["x"], [], [])
    with pytest.raises(TypeError):
        cdr.JointStateEncoder([1])
    with pytest.raises(ValueError):
        cdr.EstimateEncoder("e", "r").encode(0, 0, "", [[]] * 10, 0.0, False, True)


def test_on_the_wire_the_bytes_are_rclpys_and_read_back_as_the_message():
    """What rclpy publishes for a message object (taken raw) has the encoders' length and bytes
    but the padding; the encoders' bytes published arrive as that message at a typed subscriber."""
    ctx = rclpy.Context()
    rclpy.init(context=ctx, domain_id=int(os.environ["ROS_DOMAIN_ID"]))
    try:
        node = rclpy.create_node("cdr_wire", context=ctx)
        ex = rclpy.executors.SingleThreadedExecutor(context=ctx)
        ex.add_node(node)
        cases = [(JointState, "/cdr_wire/js", list(_joint_states(40, seed=41)), _js_bytes, _padding_js,
                  _same_js),
                 (Estimate, "/cdr_wire/est", list(_estimates(40, seed=42)), _est_bytes, _padding_est,
                  _same_est),
                 (TeleopPacket, "/cdr_wire/pkt", list(_packets(40, seed=43)), _pkt_bytes, _padding_pkt,
                  _same_pkt)]
        for typ, topic, msgs, mine, walk, same in cases:
            raw, typed = [], []
            pub = node.create_publisher(typ, topic, 100)
            node.create_subscription(typ, topic, raw.append, 100, raw=True)
            node.create_subscription(typ, topic, typed.append, 100)
            t_end = time.monotonic() + 10
            while pub.get_subscription_count() < 2:
                ex.spin_once(timeout_sec=0.02)
                assert time.monotonic() < t_end
            for m in msgs:
                pub.publish(m)                              # rclpy serializes
                pub.publish(mine(m))                        # ours, as bytes
            while len(raw) < 2 * len(msgs) or len(typed) < 2 * len(msgs):
                ex.spin_once(timeout_sec=0.02)
                assert time.monotonic() < t_end
            for i, m in enumerate(msgs):
                theirs, ours = raw[2 * i], raw[2 * i + 1]
                pad, end = walk(m)
                assert len(theirs) == len(ours) == end
                assert ours == mine(m)
                _same_but_padding(ours, theirs, pad)
                same(typed[2 * i + 1], m)
                same(typed[2 * i], typed[2 * i + 1])
        ex.shutdown()
        node.destroy_node()
    finally:
        ctx.try_shutdown()


def test_malformed_estimates_are_refused_with_a_reason_and_nothing_else():
    _fuzz(cdr.decode_estimate, [_est_bytes(m) for m in _estimates(40, seed=42)], random.Random(6), 300)


def test_malformed_packets_are_refused_with_a_reason_and_nothing_else():
    _fuzz(cdr.decode_packet, [_pkt_bytes(m) for m in _packets(40, seed=52)], random.Random(7), 300)
    with pytest.raises(cdr.MalformedCdrError, match="mac: no terminating NUL"):
        good = _pkt_bytes(next(_packets(1, seed=53)))
        cdr.decode_packet(good[:-1] + b"x")
    with pytest.raises(ValueError):
        cdr.PacketEncoder().encode(0, 0, "", 0, 0, 0, [[]] * 3)
    with pytest.raises(struct.error):
        cdr.PacketEncoder().encode(0, 0, "", -1, 0, 0, [[]] * 4)


def test_restamp_replaces_the_header_stamp_and_nothing_else():
    for m in _packets(200, seed=54):
        data = serialize_message(m)
        out = cdr.restamp(data, 12, 345)
        assert len(out) == len(data) and out[:4] == data[:4] and out[12:] == data[12:]
        back = deserialize_message(out, TeleopPacket)
        assert (back.header.stamp.sec, back.header.stamp.nanosec) == (12, 345)
        m.header.stamp.sec, m.header.stamp.nanosec = 12, 345
        _same_pkt(back, m)
    with pytest.raises(struct.error):
        cdr.restamp(data, 2**31, 0)


def test_the_clock_codec_is_rclpys():
    for t in (0, 1, 999_999_999, 1_000_000_000, 1_797_555_682_273_263_358, (2**31 - 1) * 10**9):
        m = Clock()
        m.clock.sec, m.clock.nanosec = divmod(t, 10**9)
        assert cdr.encode_clock(t) == serialize_message(m)[:12] == cdr.encode("rosgraph_msgs/msg/Clock", {
            "clock": {"sec": m.clock.sec, "nanosec": m.clock.nanosec}})
        assert cdr.decode_clock_ns(serialize_message(m)) == t
        back = deserialize_message(cdr.encode_clock(t), Clock)
        assert (back.clock.sec, back.clock.nanosec) == (m.clock.sec, m.clock.nanosec)
    for bad in (b"", b"\x00\x01\x00\x00" + bytes(7), b"\x01\x00\x00\x00" + bytes(8)):
        with pytest.raises(cdr.MalformedCdrError):
            cdr.decode_clock_ns(bad)
    with pytest.raises(struct.error):
        cdr.encode_clock(2**31 * 10**9)
