"""The compiled kernels (the C sources in this package) and their one ctypes loader.

Contract: ``load(name)`` returns ``(lib, "loaded")``, the library with the ctypes signature of
every function it exports declared, or ``(None, reason)``, and never raises; ``status()`` maps
every kernel name to "loaded" or that reason. A reason starts with ``"not built"`` (no library
beside its source), ``"unloadable"`` or ``"incomplete"`` (a function missing: a stale build). Callers without a
library run their numpy reference paths. A built kernel is used on every CPU, whatever its BLAS
rounds like: the tests hold it to the reference within a tolerance and to physical identities,
and the graph and the offline runner are bit-identical because they run the same code.

Kernels (``KERNELS``), each ``_<name>_kernel.c`` compiled to ``_<name>_kernel.so`` beside it by
the package build (setup.py's build_ext, run by ``pip install -e .``):

- ``"ieaob"``: the IEAOB / UD-IEAOB steps (3.25)-(3.27), (5.2)-(5.11) of
  :mod:`eaob_teleop.estimation.ieaob_native` and :mod:`eaob_teleop.estimation.ud`;
- ``"plant"``: the RK4 step of (3.9) for phantom_omni_3dof and phantom_omni_2dof, of
  :mod:`eaob_teleop.sim.plant_native`.

Why one loader: one place knows where the libraries are, what they export and when they may be
used, so why a kernel is not in use is one query away.
"""

from __future__ import annotations

import ctypes
from pathlib import Path

__all__ = ["KERNELS", "library_path", "load", "status", "summary"]

KERNELS = ("ieaob", "plant")

_P, _I, _D = ctypes.c_void_p, ctypes.c_int, ctypes.c_double

#: name -> {function: (restype, argtypes)}; the prototypes of the .c files
_SIGNATURES = {
    "ieaob": {
        "ud_step": (None, [_I, _I, _I] + [_P] * 11 + [_I, _I]),
        "ieaob_std_step": (_I, [_P, _I, _D] + [_P] * 11 + [_I, _I]),
        "ieaob_ud_step": (None, [_P, _I, _D] + [_P] * 11 + [_I, _I]),
        "ieaob_fused_step": (_I, [_P, _I, _D, _I, _I]),
        "ieaob_fused_ud_step": (_I, [_P, _I, _D, _I, _I]),
        "ieaob_np_sum": (_D, [_P, _I]),
        "ieaob_model_lin": (_I, [_I] + [_P] * 6),
    },
    "plant": {
        "plant_step_model": (None, [_I, _P, _P, _D, _D, _I, _I, _P]),
        "plant_acc": (None, [_I, _P, _P, _D, _I, _P, _P]),
        "plant_env_te": (None, [_I, _P, _D, _I, _P, _P]),
        "plant_env_series": (None, [_I, _I, _P, _P, _P, _I, _P, _P, _P]),
        "plant_fk_series": (None, [_I, _I, _P, _P]),
        "plant_step_tbl": (None, [_P]),
    },
}


_CACHE: dict[str, tuple[object | None, str]] = {}


def library_path(name: str) -> Path:
    """Where the package build puts kernel ``name``'s library."""
    if name not in _SIGNATURES:
        raise ValueError(f"kernel: must be one of {', '.join(KERNELS)}, got {name!r}")
    return Path(__file__).with_name(f"_{name}_kernel.so")


def _load(name: str) -> tuple[object | None, str]:
    path = library_path(name)
    if not path.exists():
        return None, f"not built: no {path.name} beside its source (pip install -e . compiles it)"
    try:
        lib = ctypes.CDLL(str(path))
    except OSError as exc:
        return None, f"unloadable: {exc}"
    for fn, (restype, argtypes) in _SIGNATURES[name].items():
        if not hasattr(lib, fn):
            return None, f"incomplete: {path.name} has no {fn} (a stale build: pip install -e .)"
        f = getattr(lib, fn)
        f.restype = restype
        f.argtypes = argtypes
    return lib, "loaded"


def load(name: str):
    """``(lib, "loaded")`` or ``(None, reason)`` for kernel ``name`` (loaded once per process).

    Raises:
        ValueError: ``name`` is not one of :data:`KERNELS`.
    """
    if name not in _CACHE:
        library_path(name)                     # validates the name
        _CACHE[name] = _load(name)
    return _CACHE[name]


def status() -> dict[str, str]:
    """Every kernel's name -> ``"loaded"`` or the reason it is not used (see :func:`load`)."""
    return {name: load(name)[1] for name in KERNELS}


def summary(st: dict[str, str] | None = None) -> str:
    """One line for a run's or a benchmark's output: ``compiled paths: ieaob loaded, ...``."""
    return "compiled paths: " + ", ".join(f"{k} {v}" for k, v in (status() if st is None else st).items())
