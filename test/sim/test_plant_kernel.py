"""Guard of the compiled plant step (native/_plant_kernel.c through sim/plant_native.py): held
to the Python RK4 reference and to physical identities.

Every environment kind the kernel implements is stepped, on both closed-form Phantom models (3-DOF
and the 2-DOF of thesis 5.4), from the same states with the same torques by a fast plant and a
``fast=False`` plant; the states must agree to 1e-12 (a rounding
difference is ~1e-16: where the C compiler fuses a multiply-add that numpy's BLAS rounds
separately, the last bit differs, so equality would hinge on the BLAS build), in and out of
contact. The kernel conserves the energy of a frictionless arm as the reference does.
Unsupported cases must fall back to the Python path, and a short bilateral run must agree on
both paths.
"""

import numpy as np
import pytest

from eaob_teleop.models import make_model
from eaob_teleop.models.phantom_omni_3dof import FRICTION_CONVERGED, THETA_CONVERGED
from eaob_teleop import native
from eaob_teleop.sim import plant_native
from eaob_teleop.sim.environment import (HuntCrossleyWall, NoEnvironment, PulseTrain, SpringWall,
                                         SumEnvironment, TaskSpaceWall)
from eaob_teleop.sim.operator import ImpedanceHand, SineForce
from eaob_teleop.sim.plant import Plant

# the reason says why: "not built: ...", "unloadable: ...", "incomplete: ..." (native.status())
needs_kernel = pytest.mark.skipif(plant_native.LIB is None,
                                  reason="plant kernel " + native.status()["plant"])

MODEL = make_model("phantom_omni_3dof")
MODEL2 = make_model("phantom_omni_2dof")
#: kernel vs reference, per state entry (rad, rad/s): rounding differences are ~1e-16
TOL = 1e-12
HAND_TERMS = [
    {"offset": 0.35, "sines": [{"amp": -0.35, "freq": 2.0943951, "phase_pi": 0.5}]},
    {"offset": 0.0, "sines": []},
    {"offset": 0.3, "sines": [{"amp": -0.3, "freq": 2.0943951, "phase_pi": 0.5}]},
]
MULTI_TERMS = [
    {"offset": 0.1, "sines": [{"amp": 0.2, "freq": 1.0}, {"amp": 0.05, "freq": 3.1, "phase": 0.4},
                              {"amp": -0.03, "freq": 7.0}]},
    {"offset": 0.0, "sines": [{"amp": 0.1, "freq": 0.6, "phase_pi": 1.45}]},
    {"offset": -0.05, "sines": [{"amp": 0.15, "freq": 2.0}, {"amp": 0.02, "freq": 5.0}]},
]
#: the 2-DOF model's friction of thesis_5_4_3 (its viscous terms are negative there)
FRICTION2 = {"vv": [-1.55e-3, -0.7e-3], "vc": [1.0e-3, 1.0e-3]}


def _environments3():
    x0 = np.asarray(MODEL.fk(np.zeros(3)))
    return {
        "none": NoEnvironment(3),
        "hand_joint": ImpedanceHand(MODEL, [1.0, 1.0, 1.0], [0.03, 0.03, 0.03], HAND_TERMS),
        "hand_joint_limited_multi": ImpedanceHand(MODEL, [2.0, 1.5, 1.0], [0.05, 0.03, 0.02],
                                                  MULTI_TERMS, force_limit=[0.05, 0.2, 0.02]),
        "hand_task": ImpedanceHand(MODEL, [40.0, 40.0, 40.0], [0.5, 0.5, 0.5],
                                   [{"offset": float(v), "sines": [{"amp": 0.01, "freq": 2.0}]}
                                    for v in x0], space="task", force_limit=[0.8, 0.8, 0.8]),
        # walls the arm starts inside, so contact and release are both integrated
        "task_wall_linear": TaskSpaceWall(MODEL, [-1.0, 0.0, 0.0], [0.004, 0.0, 0.0], 1000.0, 1.0),
        "task_wall_hc": TaskSpaceWall(MODEL, [-1.0, 0.02, 0.01], [0.004, 0.0235, 0.0984], 3.0e4, 50.0,
                                      contact_model="hunt_crossley", exponent=1.5),
        "spring_wall": SpringWall(3, [0.0, 35.0, 20.0], [0.0, -0.02, 0.01], [0.0, 0.05, 0.02],
                                  direction=[1, -1, 1]),
        "hunt_crossley": HuntCrossleyWall(3, [5.0, 50.0, 30.0], [0.01, -0.02, 0.01],
                                          exponent=[1.5, 1.2, 1.0], damping=[0.1, 0.5, 0.0],
                                          direction=[1, -1, 1]),
    }


def _environments2():
    """thesis_5_4_3's master hand and slave wall, and every other kind on the 2-DOF model."""
    x0 = np.asarray(MODEL2.fk(np.zeros(2)))
    return {
        "none": NoEnvironment(2),
        "hand_joint": ImpedanceHand(MODEL2, [1.0, 1.0], [0.03, 0.03], [HAND_TERMS[0], HAND_TERMS[2]]),
        "hand_joint_limited_multi": ImpedanceHand(MODEL2, [2.0, 1.0], [0.05, 0.02],
                                                  [MULTI_TERMS[0], MULTI_TERMS[2]], force_limit=[0.05, 0.02]),
        "hand_task": ImpedanceHand(MODEL2, [40.0, 40.0, 40.0], [0.5, 0.5, 0.5],
                                   [{"offset": float(v), "sines": [{"amp": 0.01, "freq": 2.0}]}
                                    for v in x0], space="task", force_limit=[0.8, 0.8, 0.8]),
        "task_wall_linear": TaskSpaceWall(MODEL2, [-1.0, 0.0, 0.0], [0.004, -0.011, 0.015], 1000.0, 1.0),
        "task_wall_hc": TaskSpaceWall(MODEL2, [-1.0, 0.02, 0.01], [0.004, 0.0235, 0.0984], 3.0e4, 50.0,
                                      contact_model="hunt_crossley", exponent=1.5),
        "spring_wall": SpringWall(2, [35.0, 20.0], [-0.02, 0.01], [0.05, 0.02], direction=[-1, 1]),
        "hunt_crossley": HuntCrossleyWall(2, [50.0, 30.0], [-0.02, 0.01], exponent=[1.2, 1.0],
                                          damping=[0.5, 0.0], direction=[-1, 1]),
    }


#: model name -> (model, theta, friction, environments, PD weights of the test trajectory)
CASES = {
    "phantom_omni_3dof": (MODEL, THETA_CONVERGED, FRICTION_CONVERGED, _environments3, [1.0, 1.7, 2.3]),
    "phantom_omni_2dof": (MODEL2, MODEL2.default_theta(), FRICTION2, _environments2, [1.0, 2.3]),
}
ENV_NAMES = list(_environments3())


def _pair(model_name, env, substeps=2):
    model, theta, fr = CASES[model_name][:3]
    kw = dict(substeps=substeps, environment=env)
    args = (model, theta, fr["vv"], fr["vc"], np.zeros(model.n))
    return Plant(*args, **kw), Plant(*args, fast=False, **kw)


@needs_kernel
@pytest.mark.parametrize("model_name", list(CASES))
@pytest.mark.parametrize("name", ENV_NAMES)
@pytest.mark.parametrize("substeps", [1, 2, 3])
def test_kernel_step_holds_to_the_python_reference(model_name, name, substeps):
    model, _, _, envs, w = CASES[model_name]
    env = envs()[name]
    fast, ref = _pair(model_name, env, substeps)
    assert fast.fast and not ref.fast
    rng = np.random.default_rng(substeps)
    dt = 1e-3
    contact = []
    for k in range(600):
        # PD toward a wandering target plus gravity compensation: crosses the walls
        target = 0.08 * np.sin(np.array(w) * k * dt * 6.0)
        tau = (0.4 * (target - ref.q) - 0.01 * ref.qd + model.gravity(ref.q, ref.theta)
               + rng.normal(0.0, 5e-3, model.n))
        tk = k * dt
        qf, qdf = fast.step(tau, dt, tk)
        qr, qdr = ref.step(tau, dt, tk)
        np.testing.assert_allclose(qf, qr, rtol=0, atol=TOL, err_msg=f"{name} q at k={k}")
        np.testing.assert_allclose(qdf, qdr, rtol=0, atol=TOL, err_msg=f"{name} qd at k={k}")
        assert fast.t == ref.t and fast.tau_c.tolist() == ref.tau_c.tolist()
        contact.append(bool(np.any(ref.in_contact())))
    np.testing.assert_allclose(fast.qdd, ref.qdd, rtol=1e-9, atol=TOL)
    np.testing.assert_allclose(fast.te, ref.te, rtol=1e-9, atol=TOL)
    if name.startswith(("task_wall", "spring", "hunt")):
        assert any(contact) and not all(contact), "the test should cross the wall"


@needs_kernel
@pytest.mark.parametrize("model_name", list(CASES))
def test_kernel_random_states_hold_to_the_reference(model_name):
    model, envs = CASES[model_name][0], CASES[model_name][3]
    rng = np.random.default_rng(7)
    for name, env in envs().items():
        fast, ref = _pair(model_name, env)
        for _ in range(200):
            n = model.n
            q, qd, tau = rng.uniform(-0.4, 0.4, n), rng.uniform(-2, 2, n), rng.uniform(-.1, .1, n)
            t = float(rng.uniform(0, 10))
            for p in (fast, ref):
                p.reset(q, qd, t)
            np.testing.assert_allclose(fast.step(tau, 1e-3)[1], ref.step(tau, 1e-3)[1], rtol=0,
                                       atol=TOL, err_msg=name)
        te_f, c_f = fast.env_series(np.array([0.3, 0.5]), rng.uniform(-0.4, 0.4, (2, n)),
                                    rng.uniform(-2, 2, (2, n)))
        assert te_f.shape == (2, n) and c_f.shape == (2, n)


def test_unsupported_cases_use_python_path():
    env2 = SumEnvironment([SpringWall(3, 10.0, 0.1), PulseTrain(3, 0.01, 1.0)])
    for env in (env2, PulseTrain(3, 0.01, 1.0), SineForce(MODEL, 0.01)):
        assert not _pair("phantom_omni_3dof", env)[0].fast
    planar = make_model("planar_2dof")
    assert not Plant(planar, planar.theta_nominal, 0.0, 0.0, [0.1, 0.2]).fast

    class Subclass(type(MODEL2)):            # another model's dynamics under the same name
        pass

    sub = Subclass()
    assert not Plant(sub, sub.default_theta(), 0.0, 0.0, [0.1, 0.2]).fast


@needs_kernel
@pytest.mark.parametrize("model_name", list(CASES))
def test_kernel_conserves_energy_without_friction(model_name):
    """dE/dt = qd^T tau_c = 0 for a frictionless arm at rest torque: RK4's energy error only."""
    model, theta = CASES[model_name][:2]
    q0, qd0 = [0.2, 0.3, -0.4][:model.n], [1.0, -2.0, 1.5][:model.n]
    zeros = [0.0] * model.n
    plant = Plant(model, theta, zeros, zeros, q0, qd0)
    ref = Plant(model, theta, zeros, zeros, q0, qd0, fast=False)
    assert plant.fast
    e0 = plant.energy()
    for i in range(2000):
        plant.step(zeros, 1e-3, i * 1e-3)
        ref.step(zeros, 1e-3, i * 1e-3)
    drift, drift_ref = abs(plant.energy() - e0), abs(ref.energy() - e0)
    assert drift < 1e-6 * abs(e0)
    assert abs(drift - drift_ref) < 1e-12 * abs(e0)


@needs_kernel
@pytest.mark.parametrize("scenario", ["phantom_3dof_delayed", "thesis_5_4_3"])
def test_bilateral_run_agrees_on_both_paths(monkeypatch, scenario):
    from eaob_teleop.scenario import load_scenario
    from eaob_teleop.run.bilateral import run_bilateral

    cfg = load_scenario(scenario, ["duration_s=0.6"])
    fast = run_bilateral(cfg, progress=False)
    monkeypatch.setattr(plant_native, "LIB", None)
    ref = run_bilateral(cfg, progress=False)
    for side in ("master", "slave"):
        a, b = fast.loops[side].arrays, ref.loops[side].arrays
        assert set(a) == set(b)
        for key in a:
            if a[key].dtype.kind == "f":
                np.testing.assert_allclose(a[key], b[key], rtol=1e-9, atol=1e-12, err_msg=f"{side}.{key}")
            else:
                np.testing.assert_array_equal(a[key], b[key], err_msg=f"{side}.{key}")
    assert fast.stable and ref.stable
    for side in ("master_ieaob1", "slave_ieaob1"):
        np.testing.assert_allclose(fast.metrics["estimators"][side]["force_rmse"],
                                   ref.metrics["estimators"][side]["force_rmse"], rtol=1e-6)
