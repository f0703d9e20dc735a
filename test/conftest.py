"""Session-wide test settings.

DDS isolation: every node a test starts joins a domain of this pytest process's own (unless the
caller chose one), so other ROS 2 processes on the host (another test run, a demo) cannot talk
to them. rclpy reads ROS_DOMAIN_ID when a context is initialized; subprocesses inherit it.
"""

import os

os.environ.setdefault("ROS_DOMAIN_ID", str(1 + os.getpid() % 100))


import subprocess  # noqa: E402
import time  # noqa: E402

import pytest  # noqa: E402


@pytest.fixture
def tmpfs(tmp_path):
    """``tmpfs(size)`` mounts a tmpfs of ``size`` (e.g. ``"512k"``) on a fresh directory and
    returns it; every mount is unmounted and its directory removed after the test, whatever
    happened (lazily if something still holds a file open). Skips only when not root."""
    made = []

    def mount(size: str):
        mnt = tmp_path / f"tmpfs{len(made)}"
        mnt.mkdir()
        proc = subprocess.run(["mount", "-t", "tmpfs", "-o", f"size={size}", "tmpfs", str(mnt)],
                              capture_output=True, text=True)
        if proc.returncode != 0:
            mnt.rmdir()
            if os.geteuid() != 0:
                pytest.skip(f"mounting a tmpfs needs root (euid {os.geteuid()}): {proc.stderr.strip()}")
            pytest.fail(f"mount -t tmpfs failed although root: {proc.stderr.strip()}")
        made.append(mnt)
        return mnt

    yield mount
    for mnt in made:
        for _ in range(20):
            if not os.path.ismount(mnt) or subprocess.run(["umount", str(mnt)],
                                                          capture_output=True).returncode == 0:
                break
            time.sleep(0.1)
        if os.path.ismount(mnt):
            subprocess.run(["umount", "-l", str(mnt)], capture_output=True)
        assert not os.path.ismount(mnt), f"{mnt} is still mounted"
        mnt.rmdir()
