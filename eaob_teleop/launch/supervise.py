"""Start, watch and stop the graph's processes (the part of ``ros2 launch`` this project needs).

:class:`Supervisor` starts each :class:`~eaob_teleop.launch.graph.Proc` in its own process group
(SIGINT at its default: ``env --default-signal=INT``), its output prefixed with ``[NAME]``, and
every child dies with the launcher however the launcher ends (SIGKILL included): the children get
``EAOB_DIE_WITH_PARENT`` = the launcher's pid and arm a parent-death SIGTERM
(nodes/runtime.die_with_parent). :meth:`Supervisor.supervise` waits until a signal (INT, TERM,
HUP), the duration (which starts once every node is in the graph), a critical child's exit
(:func:`exit_policy`) or no child left; then :meth:`Supervisor.stop_all` stops every child in
reverse start order: SIGINT, SIGKILL after ``STOP_TIMEOUT_S`` (default 5 s). A signal during the
stop does not cut it short. The messages and exit statuses are README "When a node dies".

Why: a launcher that leaves nodes running (orphans holding the devices) is a safety problem.
"""

from __future__ import annotations

import os
import shutil
import signal
import subprocess
import sys
import threading
import time
from pathlib import Path

from .graph import LaunchError, Proc

__all__ = ["DIE_WITH_PARENT_ENV", "Supervisor", "child_env", "exit_policy"]

#: the variable the nodes read to arm their parent-death signal (nodes/runtime.die_with_parent)
DIE_WITH_PARENT_ENV = "EAOB_DIE_WITH_PARENT"

_STOP = ("master/device", "slave/device", "master/controller", "slave/controller",
         "master/site", "slave/site", "all", "sim+sites",             # hold a device and a controller
         "phantom_sim", "master/phantom_sim", "slave/phantom_sim")    # the simulated hardware
_CONTINUE = {
    "recorder": "nothing more is recorded",
    "delay_relay": "the link is down; the controllers go to their safe torque on their link timeout "
                   "(max_packet_age_s, the scenario's controller.max_age_s, or link_timeout_s: twice "
                   "the channel's upper delay bound, at least 0.25 s)",
    "master/observer": "no estimates, so the controller sends no commands and the device's watchdog "
                       "applies zero torque plus damping",
    "slave/observer": "no estimates, so the controller sends no commands and the device's watchdog "
                      "applies zero torque plus damping",
    "recorder+relay": "nothing more is recorded and the link is down; the controllers go to their "
                      "safe torque on their link timeout",
}


def exit_policy(name: str) -> str:
    """What the exit of child ``name`` (its start name) means: "stop" (critical: the session
    stops; any name not in the table too) or "continue: WHY" (the session goes on)."""
    why = _CONTINUE.get(name)
    return "stop" if why is None else f"continue: {why}"


def child_env(base: dict | None = None) -> dict:
    """The children's environment: this interpreter's venv bin first on PATH, localhost discovery
    unless set, unbuffered Python, the parent-death request; ROS_DOMAIN_ID as it is."""
    env = dict(os.environ if base is None else base)
    env["PATH"] = f"{Path(sys.executable).parent}:{env.get('PATH', '')}"
    env["VIRTUAL_ENV"] = sys.prefix
    # the ROS wheels re-exec each interpreter once to set LD_LIBRARY_PATH unless this is set; a
    # value inherited from another venv must not stop ours from doing so
    env.pop("_ROS_WHEELS_BOOTSTRAP_COMPLETE", None)
    env["ROS_AUTOMATIC_DISCOVERY_RANGE"] = env.get("ROS_AUTOMATIC_DISCOVERY_RANGE") or "LOCALHOST"
    env["PYTHONUNBUFFERED"] = "1"
    env[DIE_WITH_PARENT_ENV] = str(os.getpid())
    return env


def _status(p: subprocess.Popen) -> int:
    """The exit status as a shell reports it (128 + N for a death by signal N)."""
    rc = p.returncode
    return 128 - rc if rc < 0 else rc


def _pump(pipe, fd: int, prefix: bytes) -> None:
    """Copy ``pipe`` to ``fd`` line by line, each line prefixed (one write per line)."""
    try:
        for line in iter(pipe.readline, b""):
            try:
                os.write(fd, prefix + (line if line.endswith(b"\n") else line + b"\n"))
            except OSError:
                pass                          # our own output is gone: keep draining the child
    finally:
        pipe.close()


class Supervisor:
    """The launcher's children. ``tag``: the log prefix (``[tag] ...`` on stderr, or through
    ``log``); ``output``: None = the children's lines prefixed on this process's stdout/stderr,
    a file = both streams of every child into it as they are; ``log_argv``: the start line names
    the command too."""

    def __init__(self, tag: str, *, env: dict | None = None, stop_timeout_s: float | None = None,
                 startup_timeout_s: float | None = None, output=None, log=None, log_argv: bool = True) -> None:
        self.tag = tag
        self.env = child_env() if env is None else env
        self.stop_timeout_s = float(os.environ.get("STOP_TIMEOUT_S", 5) if stop_timeout_s is None
                                    else stop_timeout_s)
        self.startup_timeout_s = (os.environ.get("STARTUP_TIMEOUT_S", "60") if startup_timeout_s is None
                                  else str(startup_timeout_s))
        self.output = output
        self._log = log
        self._log_argv = log_argv
        self.running: list[tuple[str, subprocess.Popen]] = []   # started, not yet seen to exit
        self.started: list[tuple[str, subprocess.Popen]] = []   # every child, in start order
        self.graph_nodes: list[str] = []                        # what the duration waits for
        #: argv prefix of the graph-up probe (two hosts: run it inside the host that sees every node)
        self.probe_prefix: list[str] = []
        #: what to release once every child is stopped, last first (run_two_hosts: the namespaces)
        self.cleanups: list = []
        self._pumps: dict[int, list[threading.Thread]] = {}
        self.reason = ""
        self._stopping = False

    # --- output ----------------------------------------------------------------------------
    def log(self, msg: str) -> None:
        if self._log is not None:
            self._log(msg)
            return
        try:
            os.write(2, f"[{self.tag}] {msg}\n".encode())
        except OSError:
            pass

    def install_signal_handlers(self) -> None:
        """INT, TERM, HUP: stop the session (:meth:`supervise`); during the stop only a line."""
        def on_signal(signum, frame):
            if self._stopping:
                self.log("signal while stopping: the stop goes on")
            elif not self.reason:
                self.reason = "signal"
        for sig in (signal.SIGINT, signal.SIGTERM, signal.SIGHUP):
            signal.signal(sig, on_signal)

    # --- start -----------------------------------------------------------------------------
    def start(self, proc: Proc) -> subprocess.Popen:
        """Start ``proc`` (its own process group; SIGINT at its default in it). Raises LaunchError
        if its executable is not on PATH."""
        if shutil.which(proc.argv[0], path=self.env.get("PATH")) is None:
            raise LaunchError(f"executable '{proc.argv[0]}' (for {proc.name}) not found; "
                              "run: bash scripts/setup.sh")
        # env --default-signal=INT: a launcher started where SIGINT is ignored (nohup, a background
        # job of a script) would hand that on, and its children would not stop on SIGINT
        argv = ["env", "--default-signal=INT", *proc.argv]
        if self.output is None:
            p = subprocess.Popen(argv, env=self.env, stdin=subprocess.DEVNULL, stdout=subprocess.PIPE,
                                 stderr=subprocess.PIPE, process_group=0)
            prefix = f"[{proc.name}] ".encode()
            self._pumps[p.pid] = [threading.Thread(target=_pump, args=(pipe, fd, prefix), daemon=True)
                                  for pipe, fd in ((p.stdout, 1), (p.stderr, 2))]
            for t in self._pumps[p.pid]:
                t.start()
        else:
            p = subprocess.Popen(argv, env=self.env, stdin=subprocess.DEVNULL, stdout=self.output,
                                 stderr=subprocess.STDOUT, process_group=0)
        self.running.append((proc.name, p))
        self.started.append((proc.name, p))
        self.graph_nodes += proc.nodes
        self.log(f"started {proc.name} (pid {p.pid})" + (f": {' '.join(proc.argv)}" if self._log_argv else ""))
        return p

    # --- stop ------------------------------------------------------------------------------
    def _reap(self, p: subprocess.Popen) -> None:
        for t in self._pumps.pop(p.pid, ()):
            t.join(timeout=1.0)                # the last lines of its output
        try:
            os.killpg(p.pid, signal.SIGTERM)  # the process group: anything the node left behind
        except OSError:
            pass

    def stop_all(self) -> bool:
        """Stop every running child in reverse start order, one at a time (the simulator, the data
        source, first; the recorder last): SIGINT (rclpy shuts down cleanly), SIGKILL after
        ``stop_timeout_s``. True if every child stopped in time with status 0."""
        ok = True
        for name, p in reversed(self.running):
            try:
                p.send_signal(signal.SIGINT)
            except OSError:
                pass
            try:
                p.wait(timeout=self.stop_timeout_s)
            except subprocess.TimeoutExpired:
                self.log(f"{name} (pid {p.pid}) did not stop within {self.stop_timeout_s:g} s: SIGKILL")
                try:
                    os.killpg(p.pid, signal.SIGKILL)
                except OSError:
                    p.kill()
                p.wait()
                ok = False
            if _status(p) != 0 and ok:
                self.log(f"{name} (pid {p.pid}) exited with status {_status(p)} when stopped")
                ok = False
            self._reap(p)
        self.running = []
        return ok

    # --- supervise -------------------------------------------------------------------------
    def _start_graph_up(self, duration: str) -> subprocess.Popen:
        return subprocess.Popen([*self.probe_prefix, sys.executable, "-m", "eaob_teleop.launch.graph_up", "--timeout",
                                 self.startup_timeout_s, *self.graph_nodes], env=self.env, process_group=0)

    def _child_exit(self, name: str, p: subprocess.Popen, graph_up: bool) -> str:
        """React to the exit of one child; returns the stop reason ("" = the session goes on)."""
        code, policy = _status(p), exit_policy(name)
        if code == 0 and os.environ.get("SITE_DONE_OK", "0") == "1":
            return f"done: {name} finished"
        if policy.startswith("continue:") and graph_up:
            self.log(f"{name} (pid {p.pid}) exited with status {code}; the session continues: "
                     f"{policy[len('continue: '):]}")
            self._degraded.append(f"{name} (pid {p.pid}, status {code})")
            return ""
        reason = f"FAILED: {name} (pid {p.pid}) exited with status {code}"
        return reason + (" before every node was up" if policy.startswith("continue:") else "")

    def supervise(self, duration: str = "0") -> int:
        """Wait (see the module doc), stop everything, report; 0 if the session ended on a signal
        or its duration with every child stopped cleanly, else 1."""
        try:
            d_s = float(duration)
        except ValueError:
            d_s = 0.0
        self._degraded: list[str] = []
        gone: list[subprocess.Popen] = []
        up = self._start_graph_up(duration) if round(d_s * 1e9) != 0 else None
        t_end = None
        while not self.reason:
            if up is not None and up.poll() is not None:
                if up.returncode == 0:
                    self.log(f"all {len(self.graph_nodes)} nodes up; running {duration} s")
                    t_end = time.monotonic() + d_s
                else:
                    self.reason = "FAILED: the graph did not come up"
                up = None
            for i, (name, p) in enumerate(self.running):
                if p.poll() is not None:
                    del self.running[i]
                    gone.append(p)
                    self.reason = self.reason or self._child_exit(name, p, up is None)
                    break
            if not self.reason and t_end is not None and time.monotonic() >= t_end:
                self.reason = f"duration {duration} s over"
            if not self.reason and not self.running:
                self.reason = "no process left"
            if not self.reason:
                time.sleep(0.1)
        # a second Ctrl-C (or TERM, HUP) while stopping must not leave half the graph running
        self._stopping = True
        if up is not None:
            up.send_signal(signal.SIGINT)
            up.wait()
        names = " ".join(n for n, _ in self.running) or "nothing left"
        self.log(f"stopping ({self.reason}): {names}")
        clean = self.stop_all()
        for p in gone:
            self._reap(p)
        return self._report(clean)

    def _report(self, clean: bool) -> int:
        if self._degraded:
            self.log(f"DEGRADED: the session went on without {', '.join(self._degraded)}; "
                     "see the output above; exit status 1")
        if self.reason.startswith("FAILED"):
            self.log(f"{self.reason}; see its output above")
            return 1
        if not clean:
            self.log("FAILED: a process did not stop cleanly")
            return 1
        if self._degraded:
            self.log("the remaining processes stopped cleanly")
            return 1
        self.log("all processes stopped cleanly")
        return 0
