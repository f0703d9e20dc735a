"""eaob_teleop.bag.cdr: the direct CDR encoder / decoder of the graph's own types.

The reference is the generic mcap_ros2 serializer built from the installed .msg definitions (what
BagWriter used for every dict before): the fast encoder must give the same bytes for every input it
takes, hand every other input to the generic path (which coerces it or names the bad field), and
its output must decode (session.py's fast decoder) to the values written. write_run_bag, which
encodes a topic at a time from columns, must write the same MCAP file, byte for byte, as the
message dicts of run_topics through the generic serializer.
"""

from __future__ import annotations

import math
import struct

import numpy as np
import pytest
from mcap_ros2._dynamic import serialize_dynamic

import eaob_teleop.bag.writer as writer_mod
from eaob_teleop.bag import BagReader, BagWriteError, BagWriter, cdr, write_timeseries_bag
from eaob_teleop.run.bag import run_topics, write_run_bag
from eaob_teleop.bag.schema import message_definition
from eaob_teleop.bag.schema import ESTIMATE_FIELDS

JS = "sensor_msgs/msg/JointState"
EST = "eaob_teleop_msgs/msg/Estimate"
PKT = "eaob_teleop_msgs/msg/TeleopPacket"
RELAY = "eaob_teleop_msgs/msg/RelayStats"
CLOCK = "rosgraph_msgs/msg/Clock"
TYPES = (JS, EST, PKT, RELAY, CLOCK)
#: a NaN with a sign and a payload (bits must survive as they are), a subnormal, -0.0, infinities
ODD = [struct.unpack("<d", b"\x01\x00\x00\x00\x00\x00\xf8\xff")[0], math.nan, -0.0, 5e-324,
       -math.inf, math.inf, 1e308]
STRINGS = ["", "a", "ab", "abc", "abcd", "joint1", "ü", "日本語", "slave_to_master", "\x7f"]


def _generic(type_name):
    return serialize_dynamic(type_name, message_definition(type_name))[type_name]


def _stamp(rng):
    kind = rng.integers(4)
    if kind == 0:
        return {"sec": int(rng.integers(-2**31, 0)), "nanosec": int(rng.integers(0, 10**9))}
    if kind == 1:
        return {"sec": 2**31 - 1, "nanosec": 2**32 - 1}
    if kind == 2:
        return {}
    return {"sec": int(rng.integers(0, 2**31)), "nanosec": int(rng.integers(0, 10**9))}


def _floats(rng, n=None):
    n = int(rng.integers(0, 7)) if n is None else n
    v = rng.normal(size=n) * 10.0 ** rng.integers(-300, 300, size=n)
    for i in range(n):
        if rng.random() < 0.3:
            v[i] = ODD[rng.integers(len(ODD))]
    form = rng.integers(4)
    return v.tolist() if form == 0 else tuple(v.tolist()) if form == 1 else v if form == 2 else \
        [np.float64(x) for x in v]


def _header(rng):
    h = {"stamp": _stamp(rng), "frame_id": STRINGS[rng.integers(len(STRINGS))]}
    return h if rng.random() < 0.9 else {}


def _message(type_name, rng):
    s = lambda: STRINGS[rng.integers(len(STRINGS))]  # noqa: E731
    if type_name == CLOCK:
        return {"clock": _stamp(rng)}
    if type_name == JS:
        m = {"header": _header(rng), "name": [s() for _ in range(rng.integers(0, 5))],
             "position": _floats(rng), "velocity": _floats(rng), "effort": _floats(rng)}
    elif type_name == EST:
        m = {"header": _header(rng), "estimator": s(), "role": s(),
             **{f: _floats(rng) for f in cdr._ESTIMATE_VECTORS},
             "nis": float(ODD[rng.integers(len(ODD))] if rng.random() < 0.3 else rng.normal()),
             "contact": bool(rng.integers(2)), "healthy": [True, False, 1, 0, np.bool_(True)][
                 rng.integers(5)]}
    elif type_name == PKT:
        m = {"header": _header(rng), "seq": [0, 1, 2**64 - 1, int(rng.integers(0, 2**62)),
                                             np.uint64(7)][rng.integers(5)],
             "send_stamp": _stamp(rng), **{f: _floats(rng) for f in (
                 "position", "velocity", "acceleration", "torque")}}
    else:
        m = {"header": _header(rng), "direction": s(),
             **{f: int(rng.integers(0, 2**63)) for f in ("sent", "delivered", "dropped")},
             **{f: [math.nan, 0.05, np.float32(0.1), 3][rng.integers(4)]
                for f in ("delay_min", "delay_mean", "delay_max", "delay_last")}}
    for f in list(m):                           # any field may be missing (its default)
        if rng.random() < 0.1:
            del m[f]
    return m


def _same(a, b):
    if isinstance(a, (list, tuple)):
        assert len(a) == len(b)
        for x, y in zip(a, b):
            _same(x, y)
    elif isinstance(a, float) or isinstance(b, float):
        assert struct.pack("<d", a) == struct.pack("<d", b)      # NaN bits and -0.0 too
    else:
        assert a == b


def _check_decoded(type_name, msg, dec):
    """The fast decoder's object against the dict that was encoded (defaults where missing)."""
    for name, kind in cdr.LAYOUTS[type_name]:
        v, got = msg.get(name), getattr(dec, name)
        if kind in (cdr.HEADER, cdr.TIME):
            h = v or {}
            st = (h.get("stamp") or {}) if kind == cdr.HEADER else h
            stamp = got.stamp if kind == cdr.HEADER else got
            assert (stamp.sec, stamp.nanosec) == (st.get("sec", 0), st.get("nanosec", 0))
            if kind == cdr.HEADER:
                assert got.frame_id == h.get("frame_id", "")
        elif kind == "float64[]":
            _same([float(x) for x in (v if v is not None else [])], list(got))
        elif kind == "float64":
            _same(float(v) if v is not None else 0.0, got)
        elif kind == "bool":
            assert got == bool(v)
        elif kind == "string[]":
            assert got == list(v or [])
        else:
            assert got == (v if v is not None else "" if kind == "string" else 0)


@pytest.mark.parametrize("type_name", TYPES)
def test_fast_encoder_equals_the_generic_serializer_byte_for_byte(type_name):
    generic = _generic(type_name)
    rng = np.random.default_rng(list(TYPES).index(type_name))
    msgs = [{}] + [_message(type_name, rng) for _ in range(300)]
    for m in msgs:
        fast = cdr.encode(type_name, m)
        assert fast is not None, m
        assert fast == generic(writer_mod._plain(m)), m
        dec = cdr.decode(type_name, fast)                  # and back through the reader replay uses
        assert dec is not None
        _check_decoded(type_name, m, dec)


def test_the_table_is_the_msg_files():
    assert tuple(ESTIMATE_FIELDS)[:11] == cdr._ESTIMATE_VECTORS
    for t in TYPES:
        assert cdr.layout_matches(t, message_definition(t)), t


def test_alignment_of_every_string_length_before_float64():
    """frame_id / name lengths 0..9 put the float64 sequences at every offset mod 8."""
    generic = _generic(JS)
    for i in range(10):
        for j in range(10):
            for k in (0, 1, 3):
                m = {"header": {"stamp": {"sec": -1, "nanosec": 5}, "frame_id": "x" * i},
                     "name": ["y" * j] * (k % 2 + 1), "position": [1.5] * k, "effort": [2.0]}
                assert cdr.encode(JS, m) == generic(m)


def test_writer_takes_the_fast_path_and_the_bag_reads_back(tmp_path, monkeypatch):
    rng = np.random.default_rng(7)
    msgs = {t: [_message(t, rng) for _ in range(40)] for t in TYPES}
    paths = {}
    for label, fast in (("fast", True), ("generic", False)):
        if not fast:
            monkeypatch.setattr(writer_mod, "fast_encoder", lambda *a, **k: None)
        paths[label] = write_timeseries_bag(tmp_path / label / "run.mcap", {
            f"/t{i}": (t, [(k * 1000, m) for k, m in enumerate(ms)])
            for i, (t, ms) in enumerate(msgs.items())})
    assert paths["fast"].read_bytes() == paths["generic"].read_bytes()
    with BagReader(paths["fast"]) as r:
        assert r.counts == {f"/t{i}": 40 for i in range(len(TYPES))}


def test_input_the_fast_path_does_not_take_goes_the_generic_way(tmp_path):
    """None from cdr.encode, then BagWriter = the generic serializer (its coercions) or its
    error naming the field."""
    gen = _generic(PKT)
    coerced = [{"seq": 3.0}, {"header": {"frame_id": 5}}, {"position": (1, "2.5")}]
    for m in coerced:
        assert cdr.encode(PKT, m) is None
    bad = [({"positon": [1.0]}, JS, "no field 'positon'"),
           ({"header": {"stamp": {"secs": 1}}}, JS, r"header.stamp: no field 'secs'"),
           ({"position": ["a"]}, JS, "cannot encode"),
           ({"position": [[1.0, 2.0]]}, JS, "cannot encode"),
           ({"position": np.zeros((2, 2))}, JS, "cannot encode"),
           ({"seq": -1}, PKT, "cannot encode"),
           ({"seq": 2**64}, PKT, "cannot encode"),
           ({"header": {"stamp": {"sec": 2**31}}}, JS, "cannot encode"),
           ({"nis": "x"}, EST, "cannot encode"),
           ({"name": "j1"}, JS, "cannot encode")]
    for m, t, _ in bad:
        assert cdr.encode(t, m) is None, m
    # a 1-element array as a float64 scalar, a list of them as float64[]: not the generic value
    assert cdr.encode(EST, {"nis": np.array([1.0])}) is None
    assert cdr.encode(JS, {"position": [np.array([1.0])]}) is None
    assert cdr.encode(EST, {"contact": np.array([0])}) is None
    with BagWriter(tmp_path / "b") as w:
        w.add_topic("/p", PKT)
        w.add_topic("/js", JS)
        w.add_topic("/e", EST)
        for m in coerced:
            w.write("/p", 1, m)
        for m, t, match in bad:
            topic = {JS: "/js", PKT: "/p", EST: "/e"}[t]
            with pytest.raises(BagWriteError, match=match):
                w.write(topic, 1, m)
    with BagReader(tmp_path / "b") as r:
        assert [m.data for m in r.messages()] == [gen(writer_mod._plain(m)) for m in coerced]


def test_numpy_inputs_take_the_fast_path():
    gen = _generic(JS)
    for dtype in (np.float64, np.float32, np.float16):
        m = {"position": np.arange(12, dtype=dtype)[::2], "velocity": np.array([np.nan], dtype),
             "effort": np.zeros(0, dtype), "header": {"stamp": {"sec": np.int32(-3),
                                                                 "nanosec": np.uint32(4)}}}
        fast = cdr.encode(JS, m)
        assert fast is not None and fast == gen(writer_mod._plain(m))


def test_a_schema_other_than_the_table_uses_the_generic_serializer(tmp_path):
    d = message_definition(JS)
    other = d.replace("float64[] velocity", "float32[] velocity")
    assert other != d and not cdr.layout_matches(JS, other)
    for a, b in (("float64[] effort", "float64[] effort\nuint8 x"),    # one more field
                 ("string frame_id", "string frame_id 'base'"),          # a default value
                 ("int32 sec", "int64 sec"),                             # a nested type
                 ("float64[] position", "float64[3] position")):         # a fixed-size array
        assert a in d and not cdr.layout_matches(JS, d.replace(a, b)), b
    assert cdr.fast_encoder(JS, other) is None and cdr.fast_encoder("std_msgs/msg/String") is None
    m = {"position": [1.0], "velocity": [2.0]}
    with BagWriter(tmp_path / "b") as w:
        w.add_topic("/js", JS, definition=other)
        w.write("/js", 1, m)
    with BagReader(tmp_path / "b") as r:
        data = next(iter(r.messages())).data
    assert data == serialize_dynamic(JS, other)[JS](m) != cdr.encode(JS, m)


def _columns_cases():
    rng = np.random.default_rng(3)
    T = 9
    st = np.array([0, 1, 999_999_999, 10**9, -1, -10**9 - 1, 2**31 * 10**9 - 1, 5, 7],
                  dtype=np.int64)
    f = lambda k: rng.normal(size=(T, k))  # noqa: E731
    nan_rows = f(3)
    nan_rows[2, 1], nan_rows[4, 0] = ODD[0], -0.0
    return T, [
        (JS, {"header.stamp": st, "header.frame_id": "ü", "name": ["joint1", "j2", ""],
              "position": nan_rows, "velocity": None, "effort": [0.0, 1.5, -2.0]}),
        (JS, {"header.stamp": st, "name": [], "effort": f(3)}),
        (JS, {"header.stamp": 12, "position": f(0)}),
        (EST, {"header.stamp": st, "estimator": "ieaob1", "role": "slave",
               **{k: f(i % 5) for i, k in enumerate(cdr._ESTIMATE_VECTORS)},
               "nis": np.r_[np.nan, rng.normal(size=T - 1)], "contact": rng.integers(0, 2, T) == 1,
               "healthy": np.ones(T, dtype=bool)}),
        (PKT, {"header.stamp": st, "header.frame_id": "master", "seq": np.arange(T) * 2**40,
               "send_stamp": st[::-1].copy(), "position": f(3), "velocity": f(3),
               "acceleration": f(3), "torque": f(2)}),
        (RELAY, {"header.stamp": st, "direction": "master_to_slave", "sent": np.arange(T),
                 "delivered": np.arange(T), "dropped": 0, "delay_min": np.full(T, np.nan),
                 "delay_mean": rng.random(T), "delay_max": 0.2, "delay_last": rng.random(T)}),
        (CLOCK, {"clock": st}),
    ]


def test_encode_columns_equals_the_messages_one_by_one():
    T, cases = _columns_cases()
    for t, cols in cases:
        dicts = cdr.dicts_from_columns(t, T, cols)
        batch = cdr.encode_columns(t, T, cols)
        assert len(batch) == len(dicts) == T
        gen = _generic(t)
        for b, d in zip(batch, dicts):
            assert b == cdr.encode(t, d) == gen(d), (t, d)
    assert cdr.encode_columns(JS, 0, {"position": np.zeros((0, 3))}) == []


def test_encode_columns_names_a_bad_column():
    T = 3
    for cols, match in (({"positon": np.zeros((T, 3))}, "no field 'positon'"),
                        ({"position": np.zeros((T + 1, 3))}, "position: expected 3 rows"),
                        ({"name": [["a"], ["b"], ["c"]]}, "name: expected the same string"),
                        ({"header.frame_id": ["a", "b", "c"]}, "frame_id: expected the same"),
                        ({"header.stamp": np.zeros(T)}, "stamp: expected integers"),
                        ({"header.stamp": np.array([0, 1, 2**31 * 10**9])}, "int32 seconds"),
                        ({"effort": np.array([["x"] * 2] * T)}, "expected numbers")):
        with pytest.raises(ValueError, match=match):
            cdr.encode_columns(JS, T, cols)
    with pytest.raises(ValueError, match="uint64 must be >= 0"):
        cdr.encode_columns(PKT, T, {"seq": np.array([0, -1, 2])})
    with pytest.raises(ValueError, match="no column layout"):
        cdr.encode_columns("std_msgs/msg/String", T, {})


@pytest.mark.parametrize("scenario", ["sample_session", "thesis_3_8_2_contact"])
def test_write_run_bag_equals_the_generic_encoding_of_run_topics(scenario, tmp_path, monkeypatch):
    from eaob_teleop.scenario import load_scenario
    from eaob_teleop.run.bilateral import run_bilateral
    from eaob_teleop.run import run_scenario

    cfg = load_scenario(scenario, ["duration_s=0.3"])
    run = run_bilateral if cfg.data.get("type") == "bilateral" else run_scenario
    result = run(cfg, progress=False)
    fast = write_run_bag(result, tmp_path / "fast")
    monkeypatch.setattr(writer_mod, "fast_encoder", lambda *a, **k: None)
    ref = write_timeseries_bag(tmp_path / "generic" / "run.mcap", run_topics(result))
    assert fast.read_bytes() == ref.read_bytes()
    assert ((tmp_path / "fast" / "metadata.yaml").read_text()
            == (tmp_path / "generic" / "metadata.yaml").read_text())
