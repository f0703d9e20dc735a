"""eaob_teleop: ament_python package (colcon on a full ROS 2 install; `pip install -e .` here).

The ROS 2 wheels, the msg build tools and the test tools are installed by scripts/setup.sh from
requirements.lock; install_requires lists only the direct runtime dependencies of the core, pinned
as in the lock (test/integration/test_setup_idempotent.py checks that they agree).
"""
import glob
import os
import shlex
import subprocess
import sys

from setuptools import Extension, find_packages, setup
from setuptools.command.build_ext import build_ext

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


# The C kernels (eaob_teleop/native/_<name>_kernel.c) are ctypes libraries, not Python extension
# modules: no Python.h, no PyInit_. They are declared as optional Extensions so that every
# standard build compiles them (`pip install -e .` runs build_ext in place; a wheel carries them)
# and build_ext below compiles each with exactly the command the kernels were validated with
# (cc -O3 -march=native -fPIC -shared -lm: the IEAOB kernel's fma contraction follows -march, so
# other flags would change the last bits of every estimate) into a plain _<name>_kernel.so.
# -march=native halves the UD step (docs/findings/estimation_kernels.md); a compiler without it
# gets the portable x86-64-v2, then no -march. No compiler (or EAOB_NO_C_KERNEL=1): one warning
# line, no library, and eaob_teleop.native.status() says "not built": the numpy paths run.
KERNEL_ARCH = ("-march=native", "-march=x86-64-v2", None)
KERNELS = [Extension(f"{PACKAGE}.native.{os.path.basename(c)[:-2]}", [os.path.relpath(c, HERE)],
                     optional=True)
           for c in sorted(glob.glob(os.path.join(HERE, PACKAGE, "native", "_*_kernel.c")))]


class build_kernels(build_ext):
    """build_ext for the ctypes kernels: a fixed compiler command, a plain .so name, optional."""

    def get_ext_filename(self, fullname):
        # (build_ext asks with the full dotted name, and with its last component alone)
        if any(fullname in (e.name, e.name.rsplit(".", 1)[1]) for e in KERNELS):
            return os.path.join(*fullname.split(".")) + ".so"
        return super().get_ext_filename(fullname)

    def run(self):
        self._not_built = []
        super().run()
        if self._not_built:
            why = "; ".join(sorted({w for _, w in self._not_built}))
            names = ", ".join(n for n, _ in self._not_built)
            print(f"WARNING: C kernels not compiled ({names}: {why}); the numpy path will be used",
                  file=sys.stderr)
            if self.inplace:   # no stale library from an older source beside the new one
                build_py = self.get_finalized_command("build_py")
                for ext in KERNELS:
                    if ext.name in {n for n, _ in self._not_built}:
                        stale = self._get_inplace_equivalent(build_py, ext)[0]
                        if os.path.exists(stale):
                            os.remove(stale)

    def build_extension(self, ext):
        if ext not in KERNELS:
            return super().build_extension(ext)
        out = self.get_ext_fullpath(ext.name)
        os.makedirs(os.path.dirname(out), exist_ok=True)
        if os.environ.get("EAOB_NO_C_KERNEL") == "1":
            self._not_built.append((ext.name, "EAOB_NO_C_KERNEL=1"))
            return
        cc = shlex.split(os.environ.get("CC") or "gcc")
        why = "no working C compiler"
        for arch in KERNEL_ARCH:
            cmd = [*cc, "-O3", *([arch] if arch else []), "-fPIC", "-shared", "-o", out + ".tmp",
                   *ext.sources, "-lm"]
            try:
                proc = subprocess.run(cmd, stdout=subprocess.PIPE, stderr=subprocess.STDOUT,
                                      text=True)
            except OSError as exc:      # no such compiler
                why = f"{cc[0]}: {exc.strerror}"
                break
            if proc.returncode == 0:
                os.replace(out + ".tmp", out)
                print(" ".join(cmd), file=sys.stderr)
                return
            why = f"{' '.join(cc)} failed (exit {proc.returncode})"
        if os.path.exists(out + ".tmp"):
            os.remove(out + ".tmp")
        self._not_built.append((ext.name, why))


setup(
    name=PACKAGE,
    version="0.1.0",
    packages=find_packages(exclude=["test", "test.*"]),
    # non-Python files the core reads at run time (a non-editable install needs them listed);
    # the kernels' C sources ship beside their libraries
    package_data={"eaob_teleop.models": ["urdf/*.urdf"], "eaob_teleop.native": ["_*_kernel.c"]},
    ext_modules=KERNELS,
    cmdclass={"build_ext": build_kernels},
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
            "eaob-compare = eaob_teleop.cli.compare:main",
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
