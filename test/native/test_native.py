"""The kernels' loader (eaob_teleop.native) and build (setup.py's build_ext): status and reasons,
the build with and without a C compiler, and the numpy paths when no library is there."""

import os
import shutil
import subprocess
import sys
from pathlib import Path

import pytest

from eaob_teleop import native

ROOT = Path(__file__).resolve().parents[2]
PREFIXES = ("loaded", "not built: ", "unloadable: ", "incomplete: ")


def test_status_names_every_kernel_with_a_known_reason():
    st = native.status()
    assert list(st) == list(native.KERNELS) == ["ieaob", "plant"]
    for name, why in st.items():
        assert why.startswith(PREFIXES), (name, why)
        lib, reason = native.load(name)
        assert reason == why and (lib is not None) == (why == "loaded")


def test_unknown_kernel_is_an_error():
    with pytest.raises(ValueError, match="kernel"):
        native.load("fortran")


def test_missing_library_is_not_built(monkeypatch, tmp_path):
    monkeypatch.setattr(native, "library_path", lambda name: tmp_path / f"_{name}_kernel.so")
    lib, why = native._load("ieaob")
    assert lib is None and why.startswith("not built: ")
    (tmp_path / "_ieaob_kernel.so").write_bytes(b"not an ELF file")
    lib, why = native._load("ieaob")
    assert lib is None and why.startswith("unloadable: ")


def _build(tmp_path, **env):
    """setup.py build_ext into tmp_path/lib (the command pip install runs); (rc, stderr, .so names)."""
    e = {**os.environ, **env}
    proc = subprocess.run([sys.executable, "setup.py", "-q", "build_ext", "--build-lib",
                           str(tmp_path / "lib"), "--build-temp", str(tmp_path / "tmp")],
                          cwd=ROOT, env=e, capture_output=True, text=True, timeout=300)
    built = sorted(p.name for p in (tmp_path / "lib").rglob("*.so"))
    return proc.returncode, proc.stderr, built


@pytest.mark.parametrize("env", [{"CC": "/bin/false"}, {"CC": "/nonexistent/gcc"},
                                 {"EAOB_NO_C_KERNEL": "1"}])
def test_build_without_a_compiler_warns_once_and_builds_nothing(tmp_path, env):
    rc, err, built = _build(tmp_path, **env)
    assert rc == 0, err
    assert built == []
    warnings = [line for line in err.splitlines() if "WARNING: C kernels not compiled" in line]
    assert len(warnings) == 1, err
    assert "the numpy path will be used" in warnings[0]


@pytest.mark.skipif(shutil.which("gcc") is None, reason="no gcc on PATH")
def test_build_with_gcc_makes_both_libraries(tmp_path):
    rc, err, built = _build(tmp_path, CC="gcc")
    assert rc == 0, err
    assert built == ["_ieaob_kernel.so", "_plant_kernel.so"]
    assert "WARNING" not in err


def test_without_libraries_the_numpy_paths_run():
    """A fresh interpreter in which no kernel library exists: every status is "not built", the
    IEAOB and the plant choose their Python paths, and a short run works."""
    code = """
from pathlib import Path
import numpy as np
from eaob_teleop import native
native.library_path = lambda name: Path("/nonexistent") / f"_{name}_kernel.so"
assert all(v.startswith("not built") for v in native.status().values()), native.status()
from eaob_teleop.estimation import ud
from eaob_teleop.estimation.ieaob import IEAOB
from eaob_teleop.models import make_model
from eaob_teleop.sim.plant import Plant
m = make_model("phantom_omni_3dof")
assert ud.KERNEL == "numpy"
for form in ("standard", "ud"):
    o = IEAOB(m, form=form)
    assert o.kernel == "numpy"
    for k in range(5):
        e = o.step(np.zeros(3), np.zeros(3), 1e-3)
    assert e.healthy
try:
    IEAOB(m, kernel="c")
    raise SystemExit("kernel='c' accepted without a library")
except ValueError as exc:
    assert "not built" in str(exc), exc
p = Plant(m, m.theta_nominal, 0.0, 0.0, np.zeros(3))
assert not p.fast
p.step(np.full(3, 0.01), 1e-3)
print("ok")
"""
    proc = subprocess.run([sys.executable, "-c", code], capture_output=True, text=True, timeout=120)
    assert proc.returncode == 0 and proc.stdout.strip().endswith("ok"), proc.stderr
