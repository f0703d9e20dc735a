"""ctypes bindings of the compiled IEAOB kernel (``_ieaob_kernel.c``, built by scripts/setup.sh).

``LIB`` is None when the library is not built; callers then use their numpy reference paths.
Pointers are passed as plain integers (addresses of persistent, C-contiguous float64/int32
buffers that the callers allocate once), which keeps a call at well under a microsecond.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

__all__ = ["LIB", "LIB_PATH", "load", "MODEL_IDS"]

LIB_PATH = Path(__file__).with_name("_ieaob_kernel.so")

#: the closed-form models whose linearization the fused step computes in C (MODEL_* of the .c)
MODEL_IDS = {"phantom_omni_3dof": 1}

_P = ctypes.c_void_p
_I = ctypes.c_int
_D = ctypes.c_double


def load(path: Path | str | None = None):
    """Load the kernel library and declare its functions; None if it is missing or unloadable."""
    p = Path(path) if path is not None else LIB_PATH
    if not p.exists():
        return None
    try:
        lib = ctypes.CDLL(str(p))
    except OSError:
        return None
    lib.ud_step.restype = None
    lib.ud_step.argtypes = [_I, _I, _I] + [_P] * 11 + [_I, _I]
    lib.ieaob_std_step.restype = _I
    lib.ieaob_std_step.argtypes = [_P, _I, _D] + [_P] * 11 + [_I, _I]
    lib.ieaob_ud_step.restype = None
    lib.ieaob_ud_step.argtypes = [_P, _I, _D] + [_P] * 11 + [_I, _I]
    # the fused step (the closed-form models' linearization in C); absent from older builds
    if hasattr(lib, "ieaob_fused_step"):
        lib.ieaob_fused_step.restype = _I
        lib.ieaob_fused_step.argtypes = [_P, _I, _D, _I, _I]
        if hasattr(lib, "ieaob_fused_ud_step"):
            lib.ieaob_fused_ud_step.restype = _I
            lib.ieaob_fused_ud_step.argtypes = [_P, _I, _D, _I, _I]
            lib.ieaob_np_sum.restype = _D
            lib.ieaob_np_sum.argtypes = [_P, _I]
        lib.ieaob_model_lin.restype = _I
        lib.ieaob_model_lin.argtypes = [_I] + [_P] * 6
    return lib


LIB = load()
