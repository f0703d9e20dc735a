"""``ros2 run eaob_teleop <node>`` / ``ros2 pkg executables eaob_teleop`` find every console script.

ros2cli is not installed here, so the executables are resolved exactly as it does
(``ros2pkg.api.get_executable_paths``, which ``ros2 run`` and ``ros2 pkg executables`` share): the
package's prefix from ``ament_index_python.get_package_prefix`` (the first prefix on
AMENT_PREFIX_PATH with ``share/ament_index/resource_index/packages/eaob_teleop``), then every file
under ``<prefix>/lib/eaob_teleop`` that ``os.access(X_OK)`` allows. The set must be the
console_scripts of setup.py (colcon installs all of them there, setup.cfg's install_scripts):

- in the venv that scripts/setup.sh made, seen by a venv interpreter (its eaob_ament_prefix.pth)
  and by a shell that sourced .venv/bin/activate (a ``ros2`` that is not the venv's interpreter,
  e.g. a full ROS 2 install's); ``deactivate`` gives AMENT_PREFIX_PATH back as it was;
- one resolved executable (``observer``) comes up as a node in the ROS graph and stops cleanly
  (exit 0, no traceback) on SIGINT, as ``ros2 run`` starts it (``[path] + argv``);
- in a prefix installed the way ``colcon build`` installs an ament_python package (its
  ``setup.py egg_info build install --single-version-externally-managed`` command).
"""

from __future__ import annotations

import ast
import os
import signal
import subprocess
import sys
import time
from pathlib import Path

import pytest
from ament_index_python import get_package_prefix

ROOT = Path(__file__).resolve().parents[1]
VENV = ROOT / ".venv"
VPY = VENV / "bin" / "python"
PKG = "eaob_teleop"


def setup_py_console_scripts() -> set[str]:
    """The console_scripts names in setup.py's setup(entry_points=...), read from the source."""
    tree = ast.parse((ROOT / "setup.py").read_text())
    for node in ast.walk(tree):
        if isinstance(node, ast.Call) and getattr(node.func, "id", None) == "setup":
            for kw in node.keywords:
                if kw.arg == "entry_points":
                    eps = ast.literal_eval(kw.value)
                    return {spec.split("=", 1)[0].strip() for spec in eps["console_scripts"]}
    raise AssertionError("no setup(entry_points=...) in setup.py")


def ros2pkg_executable_paths(package_name: str, ament_prefix_path: str) -> list[str]:
    """ros2pkg.api.get_executable_paths(package_name=...) with AMENT_PREFIX_PATH as given."""
    old = os.environ.get("AMENT_PREFIX_PATH")
    os.environ["AMENT_PREFIX_PATH"] = ament_prefix_path
    try:
        prefix_path = get_package_prefix(package_name)   # PackageNotFoundError: `ros2 run` fails
    finally:
        if old is None:
            del os.environ["AMENT_PREFIX_PATH"]
        else:
            os.environ["AMENT_PREFIX_PATH"] = old
    base_path = os.path.join(prefix_path, "lib", package_name)
    executable_paths = []
    for dirpath, dirnames, filenames in os.walk(base_path):
        dirnames[:] = [d for d in dirnames if d[0] not in ["."]]
        dirnames.sort()
        for filename in sorted(filenames):
            path = os.path.join(dirpath, filename)
            if os.access(path, os.X_OK):
                executable_paths.append(path)
    return executable_paths


def clean_env(**extra) -> dict:
    """This process's environment without AMENT_PREFIX_PATH (what setup.sh's layout must provide)
    and without the ROS wheels' re-exec guard (so a venv interpreter bootstraps as from a shell)."""
    env = {k: v for k, v in os.environ.items()
           if k not in ("AMENT_PREFIX_PATH", "_ROS_WHEELS_BOOTSTRAP_COMPLETE")}
    env.update(extra)
    return env


def venv_interpreter_ament_prefix_path() -> str:
    proc = subprocess.run([str(VPY), "-c", "import os; print(os.environ.get('AMENT_PREFIX_PATH', ''))"],
                          env=clean_env(), cwd="/", capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout.strip()


def activated_shell(script: str, **extra) -> str:
    """Run ``script`` in bash after ``source .venv/bin/activate``; its stdout."""
    proc = subprocess.run(["bash", "-c", f'. "{VENV}/bin/activate" && {script}'],
                          env=clean_env(**extra), cwd="/", capture_output=True, text=True, timeout=60)
    assert proc.returncode == 0, proc.stderr
    return proc.stdout


def assert_every_console_script(paths: list[str], prefix: Path) -> None:
    lib = prefix.resolve() / "lib" / PKG
    assert paths, f"no executables in {lib}: `ros2 pkg executables {PKG}` prints nothing"
    assert {Path(p).resolve().parent for p in paths} == {lib}, paths
    assert {os.path.basename(p) for p in paths} == setup_py_console_scripts()
    for p in paths:
        assert Path(p).is_file(), p


# --- the venv that scripts/setup.sh made -----------------------------------------------------------

def test_venv_interpreter_finds_every_console_script_in_the_venv_prefix():
    app = venv_interpreter_ament_prefix_path()
    assert str(VENV) in app.split(os.pathsep), app
    paths = ros2pkg_executable_paths(PKG, app)
    assert_every_console_script(paths, VENV)
    assert (VENV / "share" / PKG / "package.xml").is_file()


def test_activated_shell_puts_the_venv_first_and_deactivate_restores_it():
    show = 'printf "%s|" "${AMENT_PREFIX_PATH-<unset>}"'
    # nothing sourced before
    during, after = activated_shell(f"{show}; deactivate; {show}").split("|")[:2]
    assert during == str(VENV) and after == "<unset>", (during, after)
    # a ROS install sourced before: the venv is an overlay of it, first
    ros = "/opt/ros/jazzy"
    during, after = activated_shell(f"{show}; deactivate; {show}",
                                    AMENT_PREFIX_PATH=ros).split("|")[:2]
    assert during == f"{VENV}{os.pathsep}{ros}" and after == ros, (during, after)
    # activating twice adds it once
    twice = activated_shell(f'. "{VENV}/bin/activate" && {show}', AMENT_PREFIX_PATH=ros)
    assert twice.split("|")[0] == f"{VENV}{os.pathsep}{ros}", twice


def test_activated_shell_finds_every_console_script():
    app = activated_shell('printf "%s" "$AMENT_PREFIX_PATH"')
    assert_every_console_script(ros2pkg_executable_paths(PKG, app), VENV)


def test_resolved_observer_comes_up_and_stops_cleanly_on_sigint(tmp_path):
    rclpy = pytest.importorskip("rclpy")
    app = venv_interpreter_ament_prefix_path()
    [observer] = [p for p in ros2pkg_executable_paths(PKG, app) if os.path.basename(p) == "observer"]
    name = f"ros2run_observer_{os.getpid()}"
    log_path = tmp_path / "observer.log"
    ctx = rclpy.Context()
    rclpy.init(args=[], context=ctx)
    probe = rclpy.create_node("ros2run_probe", context=ctx)
    with open(log_path, "w") as log:
        # as ros2run.api.run_executable: subprocess.run([path] + argv)
        proc = subprocess.Popen([observer, "--ros-args", "-r", f"__node:={name}"],
                                env=clean_env(AMENT_PREFIX_PATH=app, PYTHONUNBUFFERED="1"),
                                cwd=tmp_path, stdout=log, stderr=subprocess.STDOUT)
    try:
        t_end = time.monotonic() + 60
        while (name, "/") not in probe.get_node_names_and_namespaces():
            assert proc.poll() is None, f"observer exited {proc.returncode}:\n{log_path.read_text()}"
            assert time.monotonic() < t_end, f"/{name} not in the graph after 60 s:\n{log_path.read_text()}"
            time.sleep(0.1)
        time.sleep(1.0)                                   # up and spinning for a while
        assert proc.poll() is None, log_path.read_text()
        proc.send_signal(signal.SIGINT)
        rc = proc.wait(timeout=30)
    finally:
        if proc.poll() is None:
            proc.kill()
            proc.wait()
        probe.destroy_node()
        rclpy.try_shutdown(context=ctx)
    out = log_path.read_text()
    assert rc == 0, f"exit {rc} after SIGINT:\n{out}"
    assert "Traceback" not in out, out


# --- a full ROS 2 install: the prefix colcon build installs -----------------------------------------

def test_colcon_install_prefix_finds_every_console_script(tmp_path):
    # colcon_core.task.python.build (no --symlink-install), run from the source directory
    build, install = tmp_path / "build", tmp_path / "install"
    python_lib = install / "lib" / f"python{sys.version_info[0]}.{sys.version_info[1]}" / "site-packages"
    python_lib.mkdir(parents=True)
    build.mkdir()
    cmd = [str(VPY), "setup.py",
           "egg_info", "--egg-base", str(build),
           "build", "--build-base", str(build / "build"),
           "install", "--prefix", str(install), "--record", str(build / "install.log"),
           "--single-version-externally-managed"]
    # (the kernels are not what this checks: no compiler run)
    env = clean_env(PYTHONPATH=str(python_lib), EAOB_NO_C_KERNEL="1")
    proc = subprocess.run(cmd, cwd=ROOT, env=env, capture_output=True, text=True, timeout=300)
    assert proc.returncode == 0, proc.stdout + proc.stderr

    paths = ros2pkg_executable_paths(PKG, str(install))
    assert_every_console_script(paths, install)
    assert (install / "share" / PKG / "package.xml").is_file()
    assert not (install / "bin").exists()                 # all of them in lib/eaob_teleop
    # one of them runs from the install (PYTHONPATH as the install's setup.bash sets it)
    [scenario] = [p for p in paths if os.path.basename(p) == "eaob-scenario"]
    run = subprocess.run([scenario, "--help"], cwd=tmp_path, env=env, capture_output=True,
                         text=True, timeout=120)
    assert run.returncode == 0 and "usage" in run.stdout.lower(), run.stdout + run.stderr
