"""network/auth.py: the codes of teleop packets and torque commands (HMAC-SHA256), against the
standard library's HMAC on the documented byte layout, and what each covers."""

import hashlib
import hmac
import os
import struct

import pytest

from eaob_teleop.network.auth import (COMMAND_TAG_PREFIX, MIN_KEY_BYTES, command_tag, load_key, packet_mac,
                                      verify_command, verify_packet)

KEY = b"k" * 32
PKT = dict(role="master", seq=(7 << 32) + 5, send_ns=1_234_567_890, position=[0.1, -0.2],
           velocity=[0.0, 1.5], acceleration=[2.0, 3.0], torque=[1e-3, -1e-4])


def _mac(**kw):
    p = {**PKT, **kw}
    return packet_mac(KEY, p["role"], p["seq"], p["send_ns"], p["position"], p["velocity"],
                      p["acceleration"], p["torque"])


def test_packet_code_is_hmac_sha256_of_the_documented_layout():
    arrays = b"".join(struct.pack(f"<I{len(a)}d", len(a), *a) for a in (
        PKT["position"], PKT["velocity"], PKT["acceleration"], PKT["torque"]))
    msg = (b"eaob_teleop/TeleopPacket/v1\x00" + struct.pack("<I", 6) + b"master"
           + struct.pack("<Qq", PKT["seq"], PKT["send_ns"]) + arrays)
    assert _mac() == hmac.new(KEY, msg, hashlib.sha256).hexdigest()
    assert len(_mac()) == 64


@pytest.mark.parametrize("change", [
    {"role": "slave"}, {"seq": PKT["seq"] + 1}, {"send_ns": PKT["send_ns"] + 1},
    {"position": [0.1, -0.2000001]}, {"velocity": [0.0, 1.5, 0.0]}, {"acceleration": [2.0]},
    {"torque": [1e-3, 1e-4]}])
def test_every_covered_field_changes_the_code(change):
    assert _mac(**change) != _mac()
    p = {**PKT, **change}
    assert not verify_packet(KEY, _mac(), p["role"], p["seq"], p["send_ns"], p["position"],
                             p["velocity"], p["acceleration"], p["torque"])


def test_verify_packet_takes_the_right_code_only():
    args = (PKT["role"], PKT["seq"], PKT["send_ns"], PKT["position"], PKT["velocity"],
            PKT["acceleration"], PKT["torque"])
    assert verify_packet(KEY, _mac(), *args)
    assert not verify_packet(b"x" * 32, _mac(), *args)                 # another key
    assert not verify_packet(KEY, "", *args) and not verify_packet(KEY, _mac()[:-1] + "0", *args)


def test_command_tag_binds_role_stamp_names_and_efforts():
    tag = command_tag(KEY, "slave", 5_000_000, ["joint1", "joint3"], [0.1, -0.1])
    assert tag.startswith(COMMAND_TAG_PREFIX) and len(tag) == len(COMMAND_TAG_PREFIX) + 64
    ok = ("slave", 5_000_000, ["joint1", "joint3"], [0.1, -0.1])
    assert verify_command(KEY, tag, *ok) is None
    for bad in (("master", *ok[1:]), ("slave", 5_000_001, *ok[2:]), ("slave", 5_000_000, ["joint1", "joint2"], ok[3]),
                (*ok[:3], [0.1, -0.10000001])):
        assert verify_command(KEY, tag, *bad) == "bad code"
    assert verify_command(KEY, "", *ok) == "unsigned"
    assert verify_command(b"y" * 32, tag, *ok) == "bad code"
    # domain separation: no packet code is a command code
    assert tag[len(COMMAND_TAG_PREFIX):] != packet_mac(KEY, "slave", 0, 5_000_000, [], [], [], [0.1, -0.1])


def test_load_key(tmp_path):
    f = tmp_path / "key"
    secret = os.urandom(24).hex().encode()
    f.write_bytes(secret + b"\n")
    f.chmod(0o600)
    assert load_key(str(f)) == (secret, [])
    f.chmod(0o644)
    key, warnings = load_key(str(f))
    assert key == secret and len(warnings) == 1 and "chmod 600" in warnings[0]
    short = tmp_path / "short"
    short.write_bytes(b"x" * (MIN_KEY_BYTES - 1))
    with pytest.raises(ValueError, match="at least 16") as info:
        load_key(str(short))
    assert "x" * (MIN_KEY_BYTES - 1) not in str(info.value)            # never the content
    with pytest.raises(ValueError, match="cannot read"):
        load_key(str(tmp_path / "missing"))
