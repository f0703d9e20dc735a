"""Shared test data for the bag tests: seeded JointState and Estimate messages."""

import numpy as np

JS = "sensor_msgs/msg/JointState"
EST = "eaob_teleop_msgs/msg/Estimate"
T0 = 1_700_000_000_000_000_000  # ns


def joint_states(n, rng=None, t0=T0, dt_ns=1_000_000):
    rng = rng or np.random.default_rng(1)
    out = []
    for k in range(n):
        t = t0 + k * dt_ns
        out.append((t, {
            "header": {"stamp": {"sec": t // 10**9, "nanosec": t % 10**9}, "frame_id": "base"},
            "name": ["j1", "j2", "j3"],
            "position": rng.normal(size=3).tolist(),
            "velocity": rng.normal(size=3).tolist(),
            "effort": [],
        }))
    return out


def estimates(n, rng=None, t0=T0, dt_ns=1_000_000):
    rng = rng or np.random.default_rng(2)
    out = []
    for k in range(n):
        t = t0 + k * dt_ns + 500_000
        out.append((t, {
            "header": {"stamp": {"sec": t // 10**9, "nanosec": t % 10**9}, "frame_id": ""},
            "estimator": "ieaob1", "role": "slave",
            "position": rng.normal(size=3).tolist(),
            "external_torque": rng.normal(size=3).tolist(),
            "theta": rng.normal(size=5).tolist(),
            "nis": float(rng.uniform(0, 5)),
            "contact": bool(k % 2), "healthy": True,
        }))
    return out
