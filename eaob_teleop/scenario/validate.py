"""Validation of scenario mappings before any run: each schema checks every key and fills the
defaults in place, and :func:`validate` dispatches on ``type`` (``single_arm``, ``bilateral``).

A failure is a :class:`~eaob_teleop.errors.ConfigError` naming the dotted key and the value:
unknown key at any level, unknown model / estimator kind / environment type / law, wrong vector
length (against the model's n, n_theta or the estimator's state size), non-finite numbers,
negative covariances or gains. Each estimator, law, operator, environment and channel is also
built once, so what its own constructor rejects is reported at load time too.
"""

from __future__ import annotations

import copy
import importlib
import inspect
import logging
import re
from collections.abc import Callable

import numpy as np

from ..checks import (boolean, check_finite_tree, check_min, join_key, mapping, matrix_or_diag, number,
                      numeric_array, vector)
from ..errors import ConfigError

__all__ = ["validate", "validate_estimator", "estimator_state_size", "build_model", "SCENARIO_TYPES",
           "SIDES"]

#: the two sides of a bilateral scenario
SIDES = ("master", "slave")

# --------------------------------------------------------------------------------------------
# estimators
# --------------------------------------------------------------------------------------------

#: constructor keywords that are (per-joint) gains: scalar, n values or n x n, > 0
_GAIN_KEYS = {"K1", "K2", "L", "K0", "cutoff", "velocity_cutoff", "dob_cutoff"}
#: contact-aware Q switches (all other contact keys are numbers >= 0 or the vectors)
_CONTACT_BOOL_KEYS = {"enabled", "freeze_params"}
#: keys of an estimator entry that are not constructor keywords
_ENTRY_KEYS = {"kind", "loop"}


def _estimator_class(key: str, kind):
    from ..estimation import ESTIMATOR_KINDS

    if not isinstance(kind, str) or kind not in ESTIMATOR_KINDS:
        raise ConfigError(key, f"unknown estimator kind; known: {', '.join(sorted(ESTIMATOR_KINDS))}", kind)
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
        from ..estimation.ieaob import StateLayout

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
    if kind in ("ieaob", "ieaob_zoh"):         # ieaob_zoh: the same constructor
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
        from ..estimation.contact import CONTACT_KEYS

        mapping(ck, contact, CONTACT_KEYS)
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

_SINGLE_ARM_KEYS = {"description", "type", "model", "model_params", "dt", "duration_s", "seed", "plant",
             "sensor", "desired", "controller", "environment", "estimators", "runner", "notes"}
_SINGLE_ARM_REQUIRED = ("model", "dt", "duration_s", "desired", "controller", "estimators")
_SINGLE_ARM_PLANT_KEYS = {"theta", "vv", "vc", "q0", "qd0", "substeps"}
_SENSOR_KEYS = {"resolution", "noise_var"}
_CONTROLLER_KEYS = {"law", "Kp", "Kd", "tau_max", "compensate_friction"}
_RUNNER_KEYS = {"divergence_bound", "merge_gap_s"}
_NAME_RE = re.compile(r"^[A-Za-z][A-Za-z0-9_]*$")


def build_model(data: dict):
    from .. import models as models_pkg

    name = data.get("model")
    params = data.get("model_params") or {}
    if not isinstance(params, dict):
        raise ConfigError("model_params", "expected a mapping", params)
    if not isinstance(name, str):
        raise ConfigError("model", "expected a model name", name)
    known = _model_names(models_pkg)
    if known and name not in known:
        raise ConfigError("model", f"unknown model; known: {', '.join(sorted(known))}", name)
    keywords = models_pkg.model_keywords(name)
    for k in params:
        if k not in keywords:
            raise ConfigError(f"model_params.{k}", f"unknown key for model {name!r}; known: "
                              f"{', '.join(sorted(keywords)) or '(none)'}", params[k])
    for k, required in keywords.items():
        if required and k not in params:
            raise ConfigError(f"model_params.{k}", f"required for model {name!r}", has_value=False)
    if "theta" in params:                 # its size is the model's n_theta: named here, not by it
        probe = _make_model(models_pkg, name, {k: v for k, v in params.items() if k != "theta"})
        vector("model_params.theta", params["theta"], probe.n_theta, scalar_ok=False,
               what=f" (n_theta of {name})")
    return _make_model(models_pkg, name, params)


def _make_model(models_pkg, name: str, params: dict):
    """``make_model(name, **params)``; what it raises becomes a ConfigError under model_params."""
    try:
        return models_pkg.make_model(name, **params)
    except ConfigError as exc:
        raise rekeyed(exc, "model_params") from None
    except (TypeError, ValueError, KeyError) as exc:
        msg = " ".join(str(exc).strip("'\"").split())
        named = list(params) if len(params) == 1 else [
            k for k in params if re.search(rf"\b{re.escape(k)}\b", msg)]
        if named:
            raise ConfigError(f"model_params.{named[0]}", msg, params[named[0]]) from None
        raise ConfigError("model_params" if params else "model", msg, params or name) from None


def rekeyed(exc: ConfigError, prefix: str) -> ConfigError:
    """``exc`` under ``prefix`` (``urdf: ...`` -> ``model_params.urdf: ...``), its text kept."""
    text = str(exc)
    if exc.key and text.startswith(exc.key + ": "):
        text = text[len(exc.key) + 2:]
    return ConfigError(join_key(prefix, exc.key) if exc.key else prefix, text, exc.value,
                       has_value=False)


def _section(key: str, v) -> dict:
    """A mapping section, copied (``None`` or absent = empty); anything else names ``key``."""
    if v is None:
        return {}
    if not isinstance(v, dict):
        raise ConfigError(key, "expected a mapping", v)
    return dict(v)


def _model_names(models_pkg) -> set[str]:
    for attr in ("MODEL_NAMES", "MODELS", "MODEL_REGISTRY", "_MODELS"):
        reg = getattr(models_pkg, attr, None)
        if reg:
            return set(reg)
    return set()


def _header(data: dict, keys, required, nested: tuple[str, ...]):
    """The top level: known and required keys, no NaN / inf outside the ``nested`` sections
    (their own validators check those), description, dt, duration_s, seed. Returns the model."""
    mapping("", data, keys, required)
    check_finite_tree("", {k: v for k, v in data.items() if k not in nested})
    if "description" in data and not isinstance(data["description"], str):
        raise ConfigError("description", "expected a string", data["description"])
    model = build_model(data)
    data["dt"] = float(number("dt", data["dt"], minimum=0.0, strict=True))
    data["duration_s"] = float(number("duration_s", data["duration_s"], minimum=0.0, strict=True))
    if data["duration_s"] < data["dt"]:
        raise ConfigError("duration_s", f"shorter than one period dt={data['dt']:g}", data["duration_s"])
    data["seed"] = int(number("seed", data.get("seed", 0), minimum=0, integer=True))
    return model


def _device_truth(key: str, p: dict, model) -> None:
    """A device's true theta, friction and initial state, defaults filled (in place)."""
    n, m = model.n, model.n_theta
    p["theta"] = vector(f"{key}.theta", p.get("theta", model.theta_nominal.tolist()), m,
                        scalar_ok=(m == 1), what=" (n_theta)")
    for k in ("vv", "vc", "q0", "qd0"):
        p[k] = vector(f"{key}.{k}", p.get(k, 0.0), n, what=" (one per joint)")


def _substeps(key: str, p: dict) -> int:
    return int(number(key, p.get("substeps", 2), minimum=1, integer=True))


def _sensor(key: str, s, n: int) -> dict:
    """An encoder: quantization step and noise variance per joint, defaults filled."""
    s = _section(key, s)
    mapping(key, s, _SENSOR_KEYS)
    res = s.get("resolution")
    s["resolution"] = None if res is None else vector(f"{key}.resolution", res, n, minimum=0.0)
    s["noise_var"] = vector(f"{key}.noise_var", s.get("noise_var", 0.0), n, minimum=0.0)
    return s


def _runner(data: dict) -> None:
    runner = _section("runner", data.get("runner"))
    mapping("runner", runner, _RUNNER_KEYS)
    runner["divergence_bound"] = float(number("runner.divergence_bound", runner.get("divergence_bound", 50.0),
                                              minimum=0.0, strict=True))
    runner["merge_gap_s"] = float(number("runner.merge_gap_s", runner.get("merge_gap_s", 0.0), minimum=0.0))
    data["runner"] = runner


def _estimator_entry(key: str, entry) -> None:
    if not isinstance(entry, dict):
        raise ConfigError(key, "expected a mapping with 'kind'", entry)
    if "kind" not in entry:
        raise ConfigError(f"{key}.kind", "missing required key", has_value=False)


def _computed_torque(ctrl, n: int) -> dict:
    """The single-arm controller: computed torque (3.39) gains, limit, friction compensation."""
    ctrl = _section("controller", ctrl)
    mapping("controller", ctrl, _CONTROLLER_KEYS, ("Kp", "Kd"))
    law = ctrl.setdefault("law", "computed_torque")
    if law != "computed_torque":
        raise ConfigError("controller.law", "unknown law; known: computed_torque", law)
    for k in ("Kp", "Kd"):
        ctrl[k] = matrix_or_diag(f"controller.{k}", ctrl[k], n, minimum=0.0, what=" (one per joint)")
    if ctrl.get("tau_max") is not None:
        ctrl["tau_max"] = vector("controller.tau_max", ctrl["tau_max"], n, minimum=0.0, strict=True)
    ctrl["compensate_friction"] = boolean("controller.compensate_friction", ctrl.get("compensate_friction", True))
    return ctrl


def _loop_estimators(ests, model) -> dict:
    """The single-arm estimators: NAME -> entry; ``null`` entries dropped; ``loop`` checked."""
    if not isinstance(ests, dict):
        raise ConfigError("estimators", "expected a mapping NAME -> {kind: ..., ...}", ests)
    ests = {k: v for k, v in ests.items() if v is not None}
    if not ests:
        raise ConfigError("estimators", "at least one estimator is needed", has_value=False)
    for name, entry in ests.items():
        key = f"estimators.{name}"
        if not isinstance(name, str) or not _NAME_RE.match(name):
            raise ConfigError(key, "estimator names are identifiers (letters, digits, _)", name)
        _estimator_entry(key, entry)
        loop = entry.get("loop", "own")
        if loop != "own":
            if not isinstance(loop, str) or loop not in ests or loop == name:
                raise ConfigError(f"{key}.loop", f"must be 'own' or another estimator's name "
                                  f"({', '.join(k for k in ests if k != name)})", loop)
            if ests[loop].get("loop", "own") != "own":
                raise ConfigError(f"{key}.loop", f"{loop!r} itself rides along another loop", loop)
        params = {k: v for k, v in entry.items() if k not in _ENTRY_KEYS}
        validate_estimator(key, entry["kind"], model, params)
    return ests


def _validate_single_arm(data: dict) -> dict:
    """Validate (and fill defaults of) a single-arm scenario in place; returns it."""
    model = _header(data, _SINGLE_ARM_KEYS, _SINGLE_ARM_REQUIRED, ("estimators",))
    n = model.n
    plant = _section("plant", data.get("plant"))
    mapping("plant", plant, _SINGLE_ARM_PLANT_KEYS)
    _device_truth("plant", plant, model)
    plant["substeps"] = _substeps("plant.substeps", plant)
    data["plant"] = plant
    data["sensor"] = _sensor("sensor", data.get("sensor"), n)
    data["desired"] = _validate_desired(data["desired"], n)
    data["controller"] = _computed_torque(data["controller"], n)
    data["environment"] = _validate_environment(data.get("environment"), n)
    _runner(data)
    data["estimators"] = _loop_estimators(data["estimators"], model)
    data.setdefault("type", "single_arm")
    return data


def _validate_desired(desired, n: int) -> list[dict]:
    from ..sim.trajectory import JOINT_KEYS, SINE_KEYS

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
    # task space (bilateral slaves): normal / point / contact_model are checked by the wall
    "task_space_wall": {"normal": ("nums", None, False), "point": ("nums", None, False),
                        "stiffness": ("num", 0.0, False), "damping": ("num", 0.0, False),
                        "contact_model": ("raw", None, False), "exponent": ("num", 0.0, True)},
}


def _validate_environment(env, n: int, model=None) -> list[dict]:
    """The environment entries, checked and cleaned (vectors broadcast to n). With ``model``
    (a bilateral slave) the task-space types are allowed too."""
    from ..sim.environment import ENVIRONMENT_TYPES, MODEL_ENVIRONMENT_TYPES

    types = dict(ENVIRONMENT_TYPES)
    if model is not None:
        types.update(MODEL_ENVIRONMENT_TYPES)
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
        known = ", ".join(sorted(types))
        if "type" not in spec:
            raise ConfigError(f"{key}.type", f"missing required key; one of {known}", has_value=False)
        kind = spec["type"]
        if not isinstance(kind, str) or kind not in types:
            raise ConfigError(f"{key}.type", f"unknown environment type; known: {known}", kind)
        cls = types[kind]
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
            if form == "raw":
                clean[k] = v
            elif form == "nums":           # numbers; their count is the constructor's to check
                numeric_array(kk, v)
                clean[k] = v
            elif form == "vec":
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
            cls(model if kind in MODEL_ENVIRONMENT_TYPES else n,
                **{k: v for k, v in clean.items() if k != "type"})
        except (ValueError, TypeError) as exc:
            msg = " ".join(str(exc).split())
            head, sep, rest = msg.partition(": ")
            if sep and head in names:
                raise ConfigError(f"{key}.{head}", rest, has_value=False) from None
            raise ConfigError(key, msg, has_value=False) from None
        out.append(clean)
    return out


# --------------------------------------------------------------------------------------------
# the bilateral schema
# --------------------------------------------------------------------------------------------

_BILATERAL_KEYS = {"description", "type", "model", "model_params", "dt", "duration_s", "seed", "plant",
             "sensor", "operator", "environment", "controller", "channel", "estimators", "runner",
             "notes"}
_BILATERAL_REQUIRED = ("model", "dt", "duration_s", "operator", "controller", "estimators")
_PLANT_SIDE_KEYS = {"theta", "vv", "vc", "q0", "qd0"}


def _validate_bilateral(data: dict) -> dict:
    """Validate (and fill defaults of) a bilateral scenario in place; returns it.

    Schema (see config/scenarios/README.md)::

        type: bilateral
        model: planar_2dof              # both devices (the observers assume the same structure)
        dt, duration_s, seed
        plant: {substeps: 2, master: {theta, vv, vc, q0, qd0}, slave: {...}}
        sensor: {master: {resolution, noise_var}, slave: {...}}
        operator: {type: ..., ...}      # eaob_teleop.sim.operator.build_operator (T_h on the master)
        environment: [{type: ...}, ...] # eaob_teleop.sim.environment.build_environment (slave)
        controller: {type: ..., ...}    # eaob_teleop.control.build_law (both sides)
        channel: {forward: SPEC, backward: SPEC} | SPEC   # eaob_teleop.network.Link.from_spec
        estimators: {master: {kind: ..., ...}, slave: {kind: ..., ...}}
        runner: {divergence_bound: 50, merge_gap_s: 0}

    Raises:
        ConfigError: the first problem, naming its dotted key.
    """
    model = _header(data, _BILATERAL_KEYS, _BILATERAL_REQUIRED,
                    ("estimators", "channel", "operator", "environment"))
    plant = _section("plant", data.get("plant"))
    mapping("plant", plant, {"substeps", "master", "slave"})
    plant["substeps"] = _substeps("plant.substeps", plant)
    for side in SIDES:
        ps = _section(f"plant.{side}", plant.get(side))
        mapping(f"plant.{side}", ps, _PLANT_SIDE_KEYS)
        _device_truth(f"plant.{side}", ps, model)
        plant[side] = ps
    data["plant"] = plant
    sensor = _section("sensor", data.get("sensor"))
    mapping("sensor", sensor, {"master", "slave"})
    data["sensor"] = {**sensor, **{side: _sensor(f"sensor.{side}", sensor.get(side), model.n) for side in SIDES}}
    _law_type(data.get("controller"))
    try:
        _bilateral_world(data, model)
    except ConfigError as exc:
        raise _side_option(exc, data.get("controller")) from None
    ests = data["estimators"]
    if not isinstance(ests, dict):
        raise ConfigError("estimators", "expected {master: {kind: ...}, slave: {kind: ...}}", ests)
    mapping("estimators", ests, SIDES, SIDES)
    for side in SIDES:
        _estimator_entry(f"estimators.{side}", ests[side])
        params = {k: v for k, v in ests[side].items() if k != "kind"}
        validate_estimator(f"estimators.{side}", ests[side]["kind"], model, params)
    _runner(data)
    return data


def _law_type(ctrl) -> None:
    """``controller.type`` is one of the law names (a mapping or list there is named too)."""
    from ..control import LAW_TYPES

    if isinstance(ctrl, dict) and "type" in ctrl and not isinstance(ctrl["type"], str):
        raise ConfigError("controller.type", f"unknown controller type; known: {', '.join(LAW_TYPES)}",
                          ctrl["type"])


def _side_option(exc: ConfigError, ctrl) -> ConfigError:
    """build_law names an option of ``controller.master`` / ``controller.slave`` by its flat key
    (``controller.Kv``): ``exc`` under the key the file has (``controller.slave.Kv``) where the
    file says which side's it is (only one side has it, or only one side's value is the one at
    fault)."""
    parts = exc.key.split(".")
    if not isinstance(ctrl, dict) or len(parts) != 2 or parts[0] != "controller":
        return exc
    name = parts[1]
    sides = [s for s in SIDES if isinstance(ctrl.get(s), dict) and name in ctrl[s]
             and _same(ctrl[s][name], exc.value)]
    if len(sides) != 1 or (name in ctrl and _same(ctrl[name], exc.value)):
        return exc
    return rekeyed(ConfigError(name, str(exc)[len(exc.key) + 2:], exc.value, has_value=False),
                   f"controller.{sides[0]}")


def _same(a, b) -> bool:
    try:
        return bool(a == b)
    except (ValueError, TypeError):       # arrays: no single truth value
        return False


def _bilateral_world(data: dict, model) -> None:
    """The operator, the environment, the channel and both laws: each built once by its own
    module, which raises ConfigError naming the key."""
    from ..control import build_law
    from ..network import Link
    from ..sim.environment import build_environment
    from ..sim.operator import build_operator

    build_operator(data["operator"], model)
    env = data.get("environment") or []
    if isinstance(env, dict):
        env = [env]
    _validate_environment(env, model.n, model)   # checked; the file's entries are kept as written
    try:
        build_environment(env, model.n, model)
    except (ValueError, TypeError, KeyError) as exc:
        raise ConfigError("environment", str(exc), has_value=False) from None
    data["environment"] = env
    link = Link.from_spec(data.get("channel"), data["seed"], key="channel", base_dir=None)
    data.setdefault("channel", None)
    # built to check the keys only: their stability warnings are logged once, by the law that
    # runs (the runner's, a controller node's), not here as well
    control_log = logging.getLogger("eaob_teleop.control")
    level = control_log.level
    control_log.setLevel(logging.ERROR)
    try:
        for side in SIDES:
            # the bounds the laws that run take (an unbounded delay's quantile; its warning
            # is theirs, once per run)
            build_law(data["controller"], model, side,
                      delay_bounds=link.stability_bounds(warn=False))
    finally:
        control_log.setLevel(level)


#: scenario ``type`` -> validator (fills defaults in place, raises ConfigError)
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
    if not isinstance(kind, str) or kind not in SCENARIO_TYPES:
        raise ConfigError("type", f"unknown scenario type; known: {', '.join(sorted(SCENARIO_TYPES))}", kind)
    return SCENARIO_TYPES[kind](data)
