"""ctypes bindings of the compiled IEAOB kernel (``native/_ieaob_kernel.c``, loaded by
:mod:`eaob_teleop.native`).

``LIB`` is None when the library is not available (``REASON`` says why); callers then use their
numpy reference paths. Pointers are passed as plain integers (addresses of persistent,
C-contiguous float64/int32 buffers that the callers allocate once), which keeps a call at well
under a microsecond.
"""

from __future__ import annotations

from .. import native

__all__ = ["LIB", "REASON", "MODEL_IDS"]

#: the closed-form models whose linearization the fused step computes in C (MODEL_* of the .c)
MODEL_IDS = {"phantom_omni_3dof": 1}

LIB, REASON = native.load("ieaob")
