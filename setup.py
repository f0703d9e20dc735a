"""eaob_teleop: ament_python package (colcon on a full ROS 2 install; `pip install -e .` here).

The ROS 2 wheels, the msg build tools and the test tools are installed by scripts/setup.sh from
requirements.lock; install_requires lists only the direct runtime dependencies of the core, pinned
as in the lock (test/integration/test_setup_idempotent.py checks that they agree).
"""
import os

from setuptools import find_packages, setup

PACKAGE = "eaob_teleop"
HERE = os.path.dirname(os.path.abspath(__file__))


def tree(src, dst):
    """data_files entries installing directory `src` (relative to this file) under `dst`, recursively."""
    entries = []
    for root, dirs, files in os.walk(os.path.join(HERE, src)):
        dirs[:] = sorted(d for d in dirs if d != "__pycache__" and not d.startswith("."))
        rel = os.path.relpath(root, HERE)
        paths = sorted(os.path.join(rel, f) for f in files if not f.startswith("."))
        if paths:
            entries.append((os.path.normpath(os.path.join(dst, os.path.relpath(rel, src))), paths))
    return entries


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    # non-Python files the core reads at run time (a non-editable install needs them listed);
    # the observer's C kernel source ships too, so an installed tree can be rebuilt by setup.sh
    package_data={"eaob_teleop.models": ["urdf/*.urdf"], "eaob_teleop.estimation": ["_ieaob_kernel.c"],
                  "eaob_teleop.sim": ["_plant_kernel.c"]},
    data_files=[
        ("share/ament_index/resource_index/packages", ["resource/" + PACKAGE]),
        ("share/" + PACKAGE, ["package.xml"]),
        *tree("config", "share/" + PACKAGE + "/config"),
    ],
    python_requires=">=3.10",
    install_requires=[
        "numpy==2.4.6",
        "pin==4.1.0",
        "filterpy==2.0.0",
        "mcap==1.6.0",
        "mcap-ros2-support==0.6.0",
        "matplotlib==3.11.2",
        "PyYAML==6.0.4",
    ],
    extras_require={"test": ["pytest"]},
    zip_safe=False,
    maintainer="eaob_teleop maintainers",
    maintainer_email="eaob@example.com",
    description="Sensorless bilateral haptic teleoperation with Improved Extended Active Observers",
    license="Apache-2.0",
    entry_points={
        "console_scripts": [
            "eaob-scenario = eaob_teleop.cli.scenario:main",
            "eaob-bench = eaob_teleop.cli.bench:main",
            "eaob-replay = eaob_teleop.cli.replay:main",
            "eaob-report = eaob_teleop.cli.report:main",
            "observer = eaob_teleop.nodes.observer:main",
            "device = eaob_teleop.nodes.device:main",
            "phantom_sim = eaob_teleop.nodes.phantom_sim:main",
            "controller = eaob_teleop.nodes.controller:main",
            "delay_relay = eaob_teleop.nodes.delay_relay:main",
            "recorder = eaob_teleop.nodes.recorder:main",
            "site = eaob_teleop.nodes.site:main",
        ],
    },
)
