"""Interoperability with independent implementations: rclpy's CDR (the recorder's raw
subscription bytes) both ways, rosbags' own rosbag2 v9 writer as the metadata.yaml reference,
and the core rule that eaob_teleop.bag imports no rclpy."""

import subprocess
import sys
from pathlib import Path

import numpy as np
import pytest
import yaml

sys.path.insert(0, str(Path(__file__).parent))
from bag_data import EST, JS, estimates, joint_states  # noqa: E402

from eaob_teleop.bag import BagReader, BagWriter  # noqa: E402

ROOT = Path(__file__).resolve().parents[2]


def test_bag_package_imports_no_rclpy():
    code = ("import sys; import eaob_teleop.bag; print(sorted(m for m in sys.modules "
            "if m.split('.')[0] in ('rclpy', 'rosidl_runtime_py')))")
    out = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True,
                         cwd=ROOT, timeout=60)
    assert out.returncode == 0, out.stderr
    assert out.stdout.strip().splitlines()[-1] == "[]"


def test_rclpy_cdr_both_ways(tmp_path):
    pytest.importorskip("rclpy")
    from rclpy.serialization import deserialize_message, serialize_message
    from sensor_msgs.msg import JointState
    eaob_msgs = pytest.importorskip("eaob_teleop_msgs.msg")

    (t_js, d_js), = joint_states(1)
    (t_est, d_est), = estimates(1)
    ros_js = JointState(name=d_js["name"], position=d_js["position"],
                        velocity=d_js["velocity"])
    ros_js.header.stamp.sec = d_js["header"]["stamp"]["sec"]
    ros_js.header.stamp.nanosec = d_js["header"]["stamp"]["nanosec"]
    ros_js.header.frame_id = "base"
    ros_est = eaob_msgs.Estimate(estimator="ieaob1", role="slave", position=d_est["position"],
                                 external_torque=d_est["external_torque"],
                                 theta=d_est["theta"], nis=d_est["nis"],
                                 contact=d_est["contact"], healthy=True)
    ros_est.header.stamp.sec = d_est["header"]["stamp"]["sec"]
    ros_est.header.stamp.nanosec = d_est["header"]["stamp"]["nanosec"]

    with BagWriter(tmp_path / "b") as w:
        w.add_topic("/raw/js", JS)
        w.add_topic("/dict/js", JS)
        w.add_topic("/raw/est", EST)
        w.add_topic("/dict/est", EST)
        w.write("/raw/js", t_js, serialize_message(ros_js))   # what a raw subscription hands over
        w.write("/dict/js", t_js, d_js)
        w.write("/raw/est", t_est, serialize_message(ros_est))
        w.write("/dict/est", t_est, d_est)
    with BagReader(tmp_path / "b") as r:
        raw = {m.topic: m.data for m in r.messages()}
        dec = {m.topic: m.msg for m in r.decoded_messages(as_dict=True)}
    # our dict encoding decodes with rclpy to the same message rclpy serialized
    assert deserialize_message(raw["/dict/js"], JointState) == ros_js
    assert deserialize_message(raw["/dict/est"], eaob_msgs.Estimate) == ros_est
    # and rclpy's bytes decode with our reader to the same values
    assert dec["/raw/js"] == dec["/dict/js"]
    assert dec["/raw/est"] == dec["/dict/est"]
    assert dec["/raw/est"]["theta"] == d_est["theta"]


def test_metadata_yaml_matches_rosbags_v9_writer(tmp_path):
    """rosbags' rosbag2 writer (version 9, mcap) as an independent reference of the layout."""
    from rosbags.interfaces import Qos, QosDurability, QosHistory, QosLiveliness
    from rosbags.interfaces import QosReliability, QosTime
    from rosbags.rosbag2 import StoragePlugin, Writer
    from rosbags.typesys import Stores, get_typestore
    ts = get_typestore(Stores.ROS2_JAZZY)
    inf = QosTime(9223372036, 854775807)
    qos = Qos(QosHistory.KEEP_LAST, 10, QosReliability.RELIABLE, QosDurability.VOLATILE, inf,
              inf, QosLiveliness.AUTOMATIC, inf, False)
    ref_dir = tmp_path / "ref"
    msg = ts.types[JS](header=ts.types["std_msgs/msg/Header"](
        stamp=ts.types["builtin_interfaces/msg/Time"](sec=1, nanosec=2), frame_id=""),
        name=["a"], position=np.array([1.0]), velocity=np.array([], float),
        effort=np.array([], float))
    with Writer(ref_dir, version=9, storage_plugin=StoragePlugin.MCAP) as w:
        c = w.add_connection("/js", JS, typestore=ts, offered_qos_profiles=[qos])
        for k in range(3):
            w.write(c, 1000 + k, ts.serialize_cdr(msg, JS))
    with BagWriter(tmp_path / "ours") as w:
        w.add_topic("/js", JS)
        for k in range(3):
            w.write("/js", 1000 + k, {"header": {"stamp": {"sec": 1, "nanosec": 2}},
                                       "name": ["a"], "position": [1.0]})
    ref = yaml.safe_load((ref_dir / "metadata.yaml").read_text())["rosbag2_bagfile_information"]
    ours = yaml.safe_load((tmp_path / "ours" / "metadata.yaml").read_text())[
        "rosbag2_bagfile_information"]
    assert set(ours) == set(ref)
    for key in ("version", "storage_identifier", "duration", "starting_time", "message_count",
                "compression_format", "compression_mode", "custom_data"):
        assert ours[key] == ref[key], key
    (tr,), (to,) = ref["topics_with_message_count"], ours["topics_with_message_count"]
    assert to == tr  # name, type, format, QoS list, RIHS01 hash, count: all equal
    assert set(ours["files"][0]) == set(ref["files"][0])
    # and the serialized CDR is byte-identical to rosbags' serializer
    with BagReader(tmp_path / "ours") as a, BagReader(ref_dir) as b:
        assert [m.data for m in a.messages()] == [m.data for m in b.messages()]
        assert a.topics["/js"].qos == b.topics["/js"].qos
