"""Scenario files: schema, loader, ``--set`` overrides and validation before any run.

One loader for the offline runner and (later) the ROS nodes' parameter files. A scenario is a
YAML mapping (config/scenarios/NAME.yaml); everything a run needs is in it::

    description: "3.7 simulation 1, clean: IEAOB-1 vs Nicosia, RTOB, NDO"   # one line, for `list`
    type: single_arm            # the runner this file is for (default single_arm)
    model: planar_2dof          # eaob_teleop.models.make_model name
    model_params: {}            # keyword arguments of make_model (optional)
    dt: 0.001                   # control / sample period (s)
    duration_s: 20.0
    seed: 0                     # encoder noise seed (every loop gets the same realization)
    plant:                      # the simulated truth
      theta: [1.0, 2.0]         # default: the model's nominal theta
      vv: [0.065, 0.065]        # default 0
      vc: [0.013, 0.013]        # default 0
      q0: [0.0, 0.0]            # default 0
      qd0: [0.0, 0.0]           # default 0
      substeps: 2               # RK4 steps per control period
    sensor: {resolution: null, noise_var: 0.0}      # encoder: quantization (rad), noise variance (rad^2)
    desired:                    # one entry per joint: q_d = offset + sum amp sin(freq t + phase)
      - {offset: 0.0, sines: [{amp: 0.5, freq: 1.0}]}
      - {sines: [{amp: 0.7, freq: 1.0, phase_pi: 0.0}]}
    controller: {law: computed_torque, Kp: [49, 49], Kd: [14, 14], tau_max: null}
    environment:                # summed; [] or omitted = free motion
      - {type: spring_wall, stiffness: [5, 10], position: [0.3, 0.3], damping: 0, direction: 1}
    estimators:                 # NAME (the metrics key) -> kind + constructor keywords
      ieaob1: {kind: ieaob, order: 1, x0: [...], P0: [...], Q: [...], R: [1.0e-7, 1.0e-7]}
      nicosia: {kind: nicosia, K1: [20, 20], K2: [500, 500], theta: [1.0, 2.0]}
      rtob_passive: {kind: rtob, cutoff: 500, loop: ieaob1}   # optional: ride along another loop
    runner: {divergence_bound: 50.0, merge_gap_s: 0.0}

Every estimator runs in its own closed loop (the controller is fed by that estimator) unless it
says ``loop: OTHER``: then it observes OTHER's loop (same measurements and torques) passively.
An estimator entry set to ``null`` (``--set estimators.rtob=null``) is dropped.

Overrides: ``key=value`` with a dotted key (list entries by index: ``plant.q0.1=0.2``); the value is
parsed as YAML (``[1e-4,1e-4]``, ``null``, ``true``). Numbers like ``1e-4`` are floats here (plain
YAML 1.1 would read them as strings).

Validation (:func:`validate`) happens before a run and raises :class:`~eaob_teleop.errors.ConfigError`
naming the dotted key and the value: unknown key at any level, unknown model / estimator kind /
environment type / controller law, wrong vector length (against the model's n, n_theta or the
estimator's state size), non-finite numbers, negative covariances or gains. Finally each estimator
is constructed once with its parameters, so anything its own constructor rejects is reported at
load time too.
"""

from __future__ import annotations

import copy
import inspect
import math
import os
import re
import sys
from collections.abc import Callable, Iterable
from dataclasses import dataclass, field
from pathlib import Path

import numpy as np
import yaml

from .checks import (boolean, check_finite_tree, check_min, join_key, mapping, matrix_or_diag, number,
                     numeric_array, vector)
from .errors import ConfigError

__all__ = [
    "Scenario",
    "load_scenario",
    "load_yaml",
    "parse_value",
    "apply_overrides",
    "validate",
    "validate_estimator",
    "estimator_state_size",
    "scenario_dirs",
    "list_scenarios",
    "find_scenario",
    "SCENARIO_TYPES",
]

# --------------------------------------------------------------------------------------------
# YAML: floats like 1e-4 and no duplicate keys
# --------------------------------------------------------------------------------------------


class _Loader(yaml.SafeLoader):
    """SafeLoader that reads ``1e-4`` as a float (YAML 1.2 style) and rejects duplicate keys."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:[0-9][0-9_]*)(?:\.[0-9_]*)?[eE][-+]?[0-9]+$"),
    list("-+0123456789"),
)


def _construct_mapping(loader, node, deep=False):
    loader.flatten_mapping(node)
    seen = set()
    for key_node, _ in node.value:
        key = loader.construct_object(key_node, deep=deep)
        if key in seen:
            line = key_node.start_mark.line + 1
            raise ConfigError(str(key), f"duplicate key (line {line})", has_value=False)
        seen.add(key)
    return yaml.SafeLoader.construct_mapping(loader, node, deep=deep)


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _construct_mapping)


def load_yaml(text_or_path) -> object:
    """Parse YAML text or a file with the scenario loader. Raises ConfigError on a syntax error."""
    if isinstance(text_or_path, Path):
        try:
            text = text_or_path.read_text(encoding="utf-8")
        except OSError as exc:
            raise ConfigError("", f"cannot read {text_or_path}: {exc.strerror}") from None
        where = str(text_or_path)
    else:
        text, where = text_or_path, "<string>"
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 - _Loader is a SafeLoader
    except yaml.YAMLError as exc:
        raise ConfigError("", f"YAML error in {where}: {exc}") from None


def parse_value(text: str):
    """An override's value: YAML-parsed (``[1e-4,1e-4]`` -> [0.0001, 0.0001]); bare text stays text."""
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506
    except yaml.YAMLError:
        return text


# --------------------------------------------------------------------------------------------
# locating scenario files
# --------------------------------------------------------------------------------------------


def scenario_dirs() -> list[Path]:
    """Where scenario names resolve, in order: $EAOB_SCENARIO_PATH (colon-separated), the source
    tree's config/scenarios, and share/eaob_teleop/config/scenarios of the install prefixes."""
    dirs: list[Path] = []
    for entry in os.environ.get("EAOB_SCENARIO_PATH", "").split(os.pathsep):
        if entry:
            dirs.append(Path(entry))
    dirs.append(Path(__file__).resolve().parents[1] / "config" / "scenarios")
    prefixes = [sys.prefix] + os.environ.get("AMENT_PREFIX_PATH", "").split(os.pathsep)
    for prefix in prefixes:
        if prefix:
            dirs.append(Path(prefix) / "share" / "eaob_teleop" / "config" / "scenarios")
    out, seen = [], set()
    for d in dirs:
        key = str(d.resolve()) if d.exists() else str(d)
        if key not in seen:
            seen.add(key)
            out.append(d)
    return out


def list_scenarios() -> list[tuple[str, str, Path]]:
    """(name, one-line description, path) of every scenario file found, first directory wins."""
    found: dict[str, tuple[str, str, Path]] = {}
    for d in scenario_dirs():
        if not d.is_dir():
            continue
        for path in sorted(d.glob("*.yaml")):
            name = path.stem
            if name in found:
                continue
            try:
                data = load_yaml(path)
                desc = str(data.get("description", "")) if isinstance(data, dict) else ""
            except ConfigError as exc:
                desc = f"(unreadable: {exc})"
            found[name] = (name, " ".join(desc.split()), path)
    return [found[k] for k in sorted(found)]


def find_scenario(name_or_path: str | os.PathLike) -> Path:
    """The file of a scenario name (config/scenarios/NAME.yaml) or an explicit path."""
    text = os.fspath(name_or_path)
    path = Path(text)
    if path.suffix in (".yaml", ".yml") or os.sep in text or path.is_file():
        if not path.is_file():
            raise ConfigError("scenario", "file not found", text)
        return path
    for d in scenario_dirs():
        candidate = d / f"{text}.yaml"
        if candidate.is_file():
            return candidate
    known = ", ".join(n for n, _, _ in list_scenarios()) or "(none found)"
    raise ConfigError("scenario", f"no scenario named {text!r}; known: {known}", has_value=False)


# --------------------------------------------------------------------------------------------
# overrides
# --------------------------------------------------------------------------------------------


def apply_overrides(data: dict, overrides: Iterable[str] | None) -> dict:
    """Apply ``key=value`` overrides (dotted keys, YAML values) to a copy of ``data``."""
    out = copy.deepcopy(data)
    for item in overrides or []:
        if "=" not in item:
            raise ConfigError("--set", "expected key=value", item)
        key, text = item.split("=", 1)
        key = key.strip()
        if not key or any(not part for part in key.split(".")):
            raise ConfigError("--set", "empty key", item)
        set_dotted(out, key, parse_value(text))
    return out


def set_dotted(data: dict, key: str, value) -> None:
    """Set ``data[a][b][...] = value`` for ``key = "a.b..."``; list entries by integer index."""
    parts = key.split(".")
    node = data
    for i, part in enumerate(parts[:-1]):
        here = ".".join(parts[: i + 1])
        if isinstance(node, dict):
            if node.get(part) is None:
                node[part] = {}
            node = node[part]
        elif isinstance(node, list):
            idx = _index(here, part, node)
            node = node[idx]
        else:
            raise ConfigError(key, f"cannot set below {'.'.join(parts[:i])!r}, which is not a mapping", node)
    last = parts[-1]
    if isinstance(node, dict):
        node[last] = value
    elif isinstance(node, list):
        node[_index(key, last, node)] = value
    else:
        raise ConfigError(key, f"cannot set below {'.'.join(parts[:-1])!r}, which is not a mapping", node)


def _index(key: str, part: str, node: list) -> int:
    try:
        idx = int(part)
    except ValueError:
        raise ConfigError(key, "list entries are addressed by an integer index", part) from None
    if not -len(node) <= idx < len(node):
        raise ConfigError(key, f"index out of range for a list of {len(node)}", idx)
    return idx


# --------------------------------------------------------------------------------------------
# estimators
# --------------------------------------------------------------------------------------------

#: constructor keywords that are (per-joint) gains: scalar, n values or n x n, > 0
_GAIN_KEYS = {"K1", "K2", "L", "K0", "cutoff", "velocity_cutoff", "dob_cutoff"}
#: contact-aware Q keys, if eaob_teleop.estimation.contact cannot be imported
_CONTACT_KEYS_FALLBACK = {"enabled", "q_te_free", "q_te_contact", "param_q_scale_contact",
                          "nis_threshold", "nis_tau_s", "te_threshold", "hold_s", "min_contact_s",
                          "freeze_params", "confirm_timeout_s"}
#: contact-aware Q switches (all other contact keys are numbers >= 0 or the vectors)
_CONTACT_BOOL_KEYS = {"enabled", "freeze_params"}
#: keys of an estimator entry that are not constructor keywords
_ENTRY_KEYS = {"kind", "loop"}


def _estimator_class(key: str, kind):
    from .estimation import ESTIMATOR_KINDS

    if not isinstance(kind, str) or kind not in ESTIMATOR_KINDS:
        raise ConfigError(key, f"unknown estimator kind; known: {', '.join(sorted(ESTIMATOR_KINDS))}", kind)
    import importlib

    module_name, class_name = ESTIMATOR_KINDS[kind]
    try:
        module = importlib.import_module(module_name, "eaob_teleop.estimation")
        return getattr(module, class_name)
    except (ImportError, AttributeError) as exc:
        raise ConfigError(key, f"estimator kind {kind!r} is not available ({exc})", has_value=False) from None


def estimator_state_size(model, params: dict) -> int:
    """State size of an IEAOB with these parameters: 2n + n_theta? + 2n? + N n (3.15)."""
    n = model.n
    order = int(params.get("order", 1))
    size = 2 * n + n * order
    if params.get("estimate_theta", True):
        size += model.n_theta
    if params.get("estimate_friction", True):
        size += 2 * n
    return size


def _ieaob_state_names(model, params: dict) -> list[str]:
    try:
        from .estimation.ieaob import StateLayout

        layout = StateLayout(model.n, model.n_theta, int(params.get("order", 1)),
                             bool(params.get("estimate_theta", True)),
                             bool(params.get("estimate_friction", True)))
        return layout.names(list(model.theta_names))
    except Exception:  # pragma: no cover - names are only decoration for messages
        return []


def validate_estimator(key: str, kind: str, model, params: dict, *, construct: bool = True) -> dict:
    """Validate one estimator's constructor keywords; returns them (unchanged values).

    Args:
        key: dotted prefix for messages, e.g. ``"estimators.ieaob1"``.
        kind: estimator kind (``ieaob``, ``nicosia``, ...).
        model: the robot model the estimator assumes.
        params: the constructor keywords.
        construct: also build the estimator once (its constructor's own checks).

    Raises:
        ConfigError: naming ``key.<param>`` and the value.
    """
    cls = _estimator_class(join_key(key, "kind"), kind)
    sig = inspect.signature(cls.__init__)
    accepted = {p.name for p in list(sig.parameters.values())[2:]
                if p.kind in (p.KEYWORD_ONLY, p.POSITIONAL_OR_KEYWORD)}
    if not isinstance(params, dict):
        raise ConfigError(key, "expected a mapping", params)
    for k in params:
        if k not in accepted:
            raise ConfigError(join_key(key, k), f"unknown key for kind {kind!r}; known: "
                              f"{', '.join(sorted(accepted | _ENTRY_KEYS))}", params[k])
    n, m = model.n, model.n_theta
    check_finite_tree(key, params)
    for k, v in params.items():
        kk = join_key(key, k)
        if k in ("theta",) and v is not None:
            vector(kk, v, m, scalar_ok=(m == 1), what=" (n_theta)")
        elif k in ("vv", "vc") and v is not None:
            vector(kk, v, n, what=" (one per joint)")
        elif k in _GAIN_KEYS and v is not None:
            matrix_or_diag(kk, v, n, minimum=0.0, strict=True, what=" (one per joint)")
    if kind == "ieaob":
        _validate_ieaob(key, model, params)
    elif kind == "kfso":
        for k in ("Q", "R", "P0"):
            if params.get(k) is not None:
                arr = numeric_array(join_key(key, k), params[k])
                check_min(join_key(key, k), np.diag(arr) if arr.ndim == 2 else arr.reshape(-1),
                           params[k], 0.0, False)
    if construct:
        try:
            cls(model, **params)
        except (ValueError, TypeError) as exc:
            msg = str(exc)
            head = msg.split(":", 1)[0].strip()
            sub = head.split(".", 1)[0]
            if sub in params:
                raise ConfigError(join_key(key, head), msg.split(":", 1)[1].strip() if ":" in msg else msg,
                                  params.get(sub) if head == sub else None) from None
            raise ConfigError(key, msg, has_value=False) from None
    return params


def _validate_ieaob(key: str, model, p: dict) -> None:
    n = model.n
    order = number(join_key(key, "order"), p.get("order", 1), minimum=1, integer=True)
    for b in ("estimate_theta", "estimate_friction", "init_from_measurement"):
        if b in p:
            boolean(join_key(key, b), p[b])
    if "form" in p and p["form"] not in ("standard", "ud"):
        raise ConfigError(join_key(key, "form"), "must be 'standard' or 'ud'", p["form"])
    if p.get("name") is not None and not isinstance(p["name"], str):
        raise ConfigError(join_key(key, "name"), "expected a string", p["name"])
    nx = estimator_state_size(model, p)
    names = _ieaob_state_names(model, p)
    what = f" (state {names})" if names and len(names) <= 30 else f" (state size {nx})"
    if p.get("x0") is not None:
        vector(join_key(key, "x0"), p["x0"], nx, scalar_ok=False, what=what)
    for k in ("P0", "Q"):
        if p.get(k) is not None:
            matrix_or_diag(join_key(key, k), p[k], nx, minimum=0.0, what=what)
    if p.get("R") is not None:
        matrix_or_diag(join_key(key, "R"), p["R"], n, minimum=0.0, strict=True, what=" (one per joint)")
    contact = p.get("contact")
    if contact is not None:
        ck = join_key(key, "contact")
        try:
            from .estimation.contact import _KEYS as contact_keys
        except ImportError:  # pragma: no cover
            contact_keys = _CONTACT_KEYS_FALLBACK
        mapping(ck, contact, contact_keys)
        for k, v in contact.items():
            kk = join_key(ck, k)
            if k in ("q_te_free", "q_te_contact"):
                vector(kk, v, n * order, minimum=0.0, what=" (the T_e chain: n * order)")
            elif k == "te_threshold":
                vector(kk, v, n, minimum=0.0, what=" (one per joint)")
            elif k in _CONTACT_BOOL_KEYS:
                boolean(kk, v)
            else:                      # thresholds, time constants, scale factors
                number(kk, v, minimum=0.0)
        if contact.get("enabled", True):
            for k in ("q_te_free", "q_te_contact", "te_threshold"):
                if k not in contact:
                    raise ConfigError(join_key(ck, k), "missing required key", has_value=False)


# --------------------------------------------------------------------------------------------
# the single-arm schema
# --------------------------------------------------------------------------------------------

_TOP_KEYS = {"description", "type", "model", "model_params", "dt", "duration_s", "seed", "plant",
             "sensor", "desired", "controller", "environment", "estimators", "runner", "notes"}
_REQUIRED = ("model", "dt", "duration_s", "desired", "controller", "estimators")
_PLANT_KEYS = {"theta", "vv", "vc", "q0", "qd0", "substeps"}
_SENSOR_KEYS = {"resolution", "noise_var"}
_CONTROLLER_KEYS = {"law", "Kp", "Kd", "tau_max", "compensate_friction"}
_RUNNER_KEYS = {"divergence_bound", "merge_gap_s"}
_NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


def _build_model(data: dict):
    from . import models as models_pkg

    name = data.get("model")
    params = data.get("model_params") or {}
    if not isinstance(params, dict):
        raise ConfigError("model_params", "expected a mapping", params)
    if not isinstance(name, str):
        raise ConfigError("model", "expected a model name", name)
    make_model = getattr(models_pkg, "make_model")
    known = _model_names(models_pkg)
    if known and name not in known:
        raise ConfigError("model", f"unknown model; known: {', '.join(sorted(known))}", name)
    try:
        return make_model(name, **params)
    except TypeError as exc:
        raise ConfigError("model_params", str(exc), params) from None
    except (KeyError, ValueError) as exc:
        msg = str(exc).strip("'\"")
        if params:
            raise ConfigError("model_params", msg, params) from None
        raise ConfigError("model", msg, name) from None


def _model_names(models_pkg) -> set[str]:
    for attr in ("MODEL_NAMES", "MODELS", "MODEL_REGISTRY", "_MODELS"):
        reg = getattr(models_pkg, attr, None)
        if reg:
            return set(reg)
    return set()


def _validate_single_arm(data: dict) -> dict:
    """Validate (and fill defaults of) a single-arm scenario in place; returns it."""
    mapping("", data, _TOP_KEYS, _REQUIRED)
    check_finite_tree("", {k: v for k, v in data.items() if k not in ("estimators",)})
    if "description" in data and not isinstance(data["description"], str):
        raise ConfigError("description", "expected a string", data["description"])
    model = _build_model(data)
    n, m = model.n, model.n_theta
    data["dt"] = float(number("dt", data["dt"], minimum=0.0, strict=True))
    data["duration_s"] = float(number("duration_s", data["duration_s"], minimum=0.0, strict=True))
    if data["duration_s"] < data["dt"]:
        raise ConfigError("duration_s", f"shorter than one period dt={data['dt']:g}", data["duration_s"])
    data["seed"] = int(number("seed", data.get("seed", 0), minimum=0, integer=True))

    plant = dict(data.get("plant") or {})
    mapping("plant", plant, _PLANT_KEYS)
    plant["theta"] = vector("plant.theta", plant.get("theta", model.theta_nominal.tolist()), m,
                             scalar_ok=(m == 1), what=" (n_theta)")
    for k in ("vv", "vc", "q0", "qd0"):
        plant[k] = vector(f"plant.{k}", plant.get(k, 0.0), n, what=" (one per joint)")
    plant["substeps"] = int(number("plant.substeps", plant.get("substeps", 2), minimum=1, integer=True))
    data["plant"] = plant

    sensor = dict(data.get("sensor") or {})
    mapping("sensor", sensor, _SENSOR_KEYS)
    res = sensor.get("resolution")
    sensor["resolution"] = None if res is None else vector("sensor.resolution", res, n, minimum=0.0)
    sensor["noise_var"] = vector("sensor.noise_var", sensor.get("noise_var", 0.0), n, minimum=0.0)
    data["sensor"] = sensor

    data["desired"] = _validate_desired(data["desired"], n)

    ctrl = dict(data["controller"] or {})
    mapping("controller", ctrl, _CONTROLLER_KEYS, ("Kp", "Kd"))
    law = ctrl.setdefault("law", "computed_torque")
    if law != "computed_torque":
        raise ConfigError("controller.law", "unknown law; known: computed_torque", law)
    for k in ("Kp", "Kd"):
        ctrl[k] = matrix_or_diag(f"controller.{k}", ctrl[k], n, minimum=0.0, what=" (one per joint)")
    if ctrl.get("tau_max") is not None:
        ctrl["tau_max"] = vector("controller.tau_max", ctrl["tau_max"], n, minimum=0.0, strict=True)
    ctrl["compensate_friction"] = boolean("controller.compensate_friction", ctrl.get("compensate_friction", True))
    data["controller"] = ctrl

    data["environment"] = _validate_environment(data.get("environment"), n)

    runner = dict(data.get("runner") or {})
    mapping("runner", runner, _RUNNER_KEYS)
    runner["divergence_bound"] = float(number("runner.divergence_bound", runner.get("divergence_bound", 50.0),
                                               minimum=0.0, strict=True))
    runner["merge_gap_s"] = float(number("runner.merge_gap_s", runner.get("merge_gap_s", 0.0), minimum=0.0))
    data["runner"] = runner

    ests = data["estimators"]
    if not isinstance(ests, dict):
        raise ConfigError("estimators", "expected a mapping NAME -> {kind: ..., ...}", ests)
    ests = {k: v for k, v in ests.items() if v is not None}
    if not ests:
        raise ConfigError("estimators", "at least one estimator is needed", has_value=False)
    for name, entry in ests.items():
        key = f"estimators.{name}"
        if not isinstance(name, str) or not _NAME_RE.match(name):
            raise ConfigError(key, "estimator names are identifiers (letters, digits, _)", name)
        if not isinstance(entry, dict):
            raise ConfigError(key, "expected a mapping with 'kind'", entry)
        if "kind" not in entry:
            raise ConfigError(f"{key}.kind", "missing required key", has_value=False)
        loop = entry.get("loop", "own")
        if loop != "own":
            if loop not in ests or loop == name:
                raise ConfigError(f"{key}.loop", f"must be 'own' or another estimator's name "
                                  f"({', '.join(k for k in ests if k != name)})", loop)
            if ests[loop].get("loop", "own") != "own":
                raise ConfigError(f"{key}.loop", f"{loop!r} itself rides along another loop", loop)
        params = {k: v for k, v in entry.items() if k not in _ENTRY_KEYS}
        validate_estimator(key, entry["kind"], model, params)
    data["estimators"] = ests
    data.setdefault("type", "single_arm")
    return data


def _validate_desired(desired, n: int) -> list[dict]:
    from .sim.trajectory import JOINT_KEYS, SINE_KEYS

    if not isinstance(desired, list):
        raise ConfigError("desired", f"expected a list with one entry per joint ({n})", desired)
    if len(desired) != n:
        raise ConfigError("desired", f"expected {n} entries (one per joint), got {len(desired)}", desired)
    out = []
    for i, joint in enumerate(desired):
        key = f"desired.{i}"
        mapping(key, joint, JOINT_KEYS)
        entry = {"offset": float(number(f"{key}.offset", joint.get("offset", 0.0))), "sines": []}
        sines = joint.get("sines") or []
        if not isinstance(sines, list):
            raise ConfigError(f"{key}.sines", "expected a list of {amp, freq, phase}", sines)
        for j, term in enumerate(sines):
            tk = f"{key}.sines.{j}"
            mapping(tk, term, SINE_KEYS, ("amp",))
            if "phase" in term and "phase_pi" in term:
                raise ConfigError(tk, "give phase (rad) or phase_pi (units of pi), not both", term)
            t = {"amp": float(number(f"{tk}.amp", term["amp"])),
                 "freq": float(number(f"{tk}.freq", term.get("freq", 1.0)))}
            if "phase_pi" in term:
                t["phase_pi"] = float(number(f"{tk}.phase_pi", term["phase_pi"]))
            else:
                t["phase"] = float(number(f"{tk}.phase", term.get("phase", 0.0)))
            entry["sines"].append(t)
        out.append(entry)
    return out


#: per environment type: key -> (kind, minimum); kind "vec" = scalar or n values, "num" = scalar
_ENV_SPECS: dict[str, dict[str, tuple[str, float | None, bool]]] = {
    "spring_wall": {"stiffness": ("vec", 0.0, False), "position": ("vec", None, False),
                    "damping": ("vec", 0.0, False), "direction": ("dir", None, False)},
    "pulse": {"peak": ("vec", None, False), "period": ("num", 0.0, True), "duty": ("duty", 0.0, False),
              "start": ("num", None, False), "contact_threshold": ("num", 0.0, False)},
    "square_wave": {"level": ("vec", None, False), "low": ("vec", None, False), "period": ("num", 0.0, True),
                    "duty": ("duty", 0.0, False), "start": ("num", None, False),
                    "contact_threshold": ("num", 0.0, False)},
    "raised_cosine": {"peak": ("vec", None, False), "period": ("num", 0.0, True),
                      "start": ("num", None, False), "contact_threshold": ("num", 0.0, False)},
    "hunt_crossley": {"stiffness": ("vec", 0.0, False), "position": ("vec", None, False),
                      "exponent": ("vec", 0.0, True), "damping": ("vec", 0.0, False),
                      "direction": ("dir", None, False)},
}


def _validate_environment(env, n: int) -> list[dict]:
    from .sim.environment import ENVIRONMENT_TYPES

    if env is None:
        return []
    if isinstance(env, dict):
        env = [env]
    if not isinstance(env, list):
        raise ConfigError("environment", "expected a list of {type: ..., ...}", env)
    out = []
    for i, spec in enumerate(env):
        key = f"environment.{i}"
        if not isinstance(spec, dict):
            raise ConfigError(key, "expected a mapping with 'type'", spec)
        kind = spec.get("type")
        if kind not in ENVIRONMENT_TYPES:
            raise ConfigError(f"{key}.type", f"unknown environment type; known: {', '.join(sorted(ENVIRONMENT_TYPES))}",
                              kind)
        cls = ENVIRONMENT_TYPES[kind]
        params = list(inspect.signature(cls.__init__).parameters.values())[2:]
        names = {p.name for p in params}
        required = [p.name for p in params if p.default is inspect.Parameter.empty]
        mapping(key, spec, names | {"type"}, required)
        clean = {"type": kind}
        for k, v in spec.items():
            if k == "type":
                continue
            kk = f"{key}.{k}"
            form, minimum, strict = _ENV_SPECS.get(kind, {}).get(k, ("num", None, False))
            if form == "vec":
                clean[k] = vector(kk, v, n, minimum=minimum, strict=strict, what=" (one per joint)")
            elif form == "dir":
                vec = vector(kk, v, n, what=" (one per joint)")
                if any(d not in (1.0, -1.0) for d in vec):
                    raise ConfigError(kk, "entries must be +1 or -1", v)
                clean[k] = vec
            elif form == "duty":
                clean[k] = float(number(kk, v, minimum=0.0, maximum=1.0))
            else:
                clean[k] = float(number(kk, v, minimum=minimum, strict=strict))
        try:
            cls(n, **{k: v for k, v in clean.items() if k != "type"})
        except ValueError as exc:
            raise ConfigError(key, str(exc), has_value=False) from None
        out.append(clean)
    return out


#: scenario ``type`` -> validator (fills defaults in place, raises ConfigError). Other runners
#: (bilateral teleoperation) register theirs here.
def _validate_bilateral(data: dict) -> dict:
    """``type: bilateral`` (two devices, operator, environment, laws, channel): see
    :func:`eaob_teleop.sim.bilateral.validate_bilateral`."""
    from .sim.bilateral import validate_bilateral

    return validate_bilateral(data)


SCENARIO_TYPES: dict[str, Callable[[dict], dict]] = {"single_arm": _validate_single_arm,
                                                     "bilateral": _validate_bilateral}


def validate(data) -> dict:
    """Validate a scenario mapping and fill its defaults; returns a new dict.

    Raises:
        ConfigError: the first problem found, naming its dotted key and value.
    """
    if not isinstance(data, dict):
        raise ConfigError("", "a scenario file must be a YAML mapping", data)
    data = copy.deepcopy(data)
    kind = data.get("type", "single_arm")
    if kind not in SCENARIO_TYPES:
        raise ConfigError("type", f"unknown scenario type; known: {', '.join(sorted(SCENARIO_TYPES))}", kind)
    return SCENARIO_TYPES[kind](data)


# --------------------------------------------------------------------------------------------
# the loaded scenario
# --------------------------------------------------------------------------------------------


@dataclass
class Scenario:
    """A validated scenario: ``data`` is the mapping with defaults filled in (plain YAML types).

    Attributes:
        name: scenario name (file stem, or "<string>").
        data: validated mapping.
        path: source file, if any.
        overrides: the ``key=value`` overrides applied.
    """

    name: str
    data: dict
    path: Path | None = None
    overrides: list[str] = field(default_factory=list)

    def __getitem__(self, key: str):
        return self.data[key]

    @property
    def description(self) -> str:
        return str(self.data.get("description", ""))

    @property
    def dt(self) -> float:
        return float(self.data["dt"])

    @property
    def duration_s(self) -> float:
        return float(self.data["duration_s"])

    @property
    def seed(self) -> int:
        return int(self.data["seed"])

    def build_model(self):
        """The robot model (the plant's structure; the observers assume the same structure)."""
        return _build_model(self.data)

    def to_yaml(self) -> str:
        """The resolved scenario as YAML text: ``data`` (defaults filled, overrides applied)
        under a one-line comment naming the scenario. :func:`load_scenario` on a file with this
        text gives the same ``data`` (what ``eaob-scenario run`` writes to DIR/scenario.yaml and
        scripts/run_all.sh to bags/<session>/scenario.yaml)."""
        return (f"# resolved scenario {self.name!r} (defaults filled, overrides applied)\n"
                + yaml.safe_dump(self.data, sort_keys=False))

    @classmethod
    def from_dict(cls, data: dict, name: str = "<string>", overrides: Iterable[str] | None = None,
                  path: Path | None = None) -> "Scenario":
        overrides = list(overrides or [])
        return cls(name=name, data=validate(apply_overrides(data, overrides)), path=path,
                   overrides=overrides)


def load_scenario(name_or_path, overrides: Iterable[str] | None = None) -> Scenario:
    """Load, override and validate a scenario by name (config/scenarios/NAME.yaml) or path.

    Args:
        name_or_path: a scenario name or a path to a YAML file.
        overrides: ``key=value`` strings (``--set``), applied before validation.

    Raises:
        ConfigError: file not found, YAML error, or any validation failure.
    """
    path = find_scenario(name_or_path)
    data = load_yaml(path)
    return Scenario.from_dict(data if data is not None else {}, name=path.stem, overrides=overrides,
                              path=path)
