"""ctypes bindings of the compiled IEAOB kernel (``_ieaob_kernel.c``, built by scripts/setup.sh).

``LIB`` is None when the library is not built; callers then use their numpy reference paths.
Pointers are passed as plain integers (addresses of persistent, C-contiguous float64/int32
buffers that the callers allocate once), which keeps a call at well under a microsecond.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

__all__ = ["LIB", "LIB_PATH", "load"]

LIB_PATH = Path(__file__).with_name("_ieaob_kernel.so")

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
    return lib


LIB = load()
