"""Model-independent identity checks shared by the test_<model>.py files of test/models.

Every check compares a model method with an independent answer (finite differences of another
method, numpy's linear algebra, Christoffel symbols built from finite differences of M) and
returns the measured error so the calling test asserts it against a stated tolerance.

Finite differences are central with step H = 1e-6: truncation error ~ H^2 |f'''| / 6 ~ 1e-13 and
rounding ~ eps |f| / H ~ 1e-10, both relative, well below the 1e-6 (1e-7 for fk) asserted.
"""

from __future__ import annotations

import numpy as np

H = 1e-6


def rel_err(a, b, floor: float = 1e-300) -> float:
    """max |a - b| / max(max |b|, floor); with b == 0 this is the absolute error over floor."""
    a = np.asarray(a, dtype=float)
    b = np.asarray(b, dtype=float)
    scale = max(float(np.max(np.abs(b))) if b.size else 0.0, floor)
    return float(np.max(np.abs(a - b))) / scale if a.size else 0.0


def sample_states(model, rng: np.random.Generator, count: int, theta_spread: float = 0.2):
    """(q, qd, qdd, tau, theta) tuples: q uniform in the limits, theta = nominal * U(1 +- spread)"""
    lo, hi = model.joint_limits()
    scale = np.abs(model.theta_nominal)
    states = []
    for _ in range(count):
        q = rng.uniform(lo, hi)
        qd = rng.normal(size=model.n)
        qdd = rng.normal(size=model.n)
        theta = model.theta_nominal * rng.uniform(
            1.0 - theta_spread, 1.0 + theta_spread, model.n_theta
        )
        # a torque of the size of the model's own rigid-body torques
        tau_scale = float(np.max(np.abs(model.rnea(q, qd, qdd, theta)))) + float(np.max(scale))
        tau = rng.normal(size=model.n) * tau_scale
        states.append((q, qd, qdd, tau, theta))
    return states


def central_diff(f, x: np.ndarray, h: float = H) -> np.ndarray:
    """Jacobian df/dx (m, len(x)) of a vector function by central differences."""
    x = np.asarray(x, dtype=float)
    cols = []
    for i in range(x.size):
        e = np.zeros_like(x)
        e[i] = h
        cols.append(
            (np.asarray(f(x + e), dtype=float) - np.asarray(f(x - e), dtype=float)) / (2 * h)
        )
    return np.stack(cols, axis=-1)


def min_inertia_eigenvalue(model, thetas, qs) -> float:
    """Smallest eigenvalue of M over all (q, theta); also checks M is symmetric (exactly)."""
    worst = np.inf
    for theta in thetas:
        for q in qs:
            M = model.inertia(q, theta)
            assert np.array_equal(M, M.T), f"M not symmetric at q={q}"
            worst = min(worst, float(np.linalg.eigvalsh(M)[0]))
    return worst


def grid(model, points_per_joint: int) -> list[np.ndarray]:
    """A full grid over the joint_limits box."""
    lo, hi = model.joint_limits()
    axes = [np.linspace(a, b, points_per_joint) for a, b in zip(lo, hi, strict=True)]
    return [
        np.array(p) for p in np.stack(np.meshgrid(*axes, indexing="ij"), -1).reshape(-1, model.n)
    ]


def skew_error(model, q, qd, theta) -> float:
    """max |S + S^T| / max |M_dot| for S = M_dot - 2 C (0 when skew-symmetric)."""
    S = model.inertia_dot(q, qd, theta) - 2.0 * model.coriolis(q, qd, theta)
    scale = max(
        float(np.max(np.abs(model.inertia_dot(q, qd, theta)))),
        float(np.max(np.abs(model.inertia(q, theta)))),
    )
    return float(np.max(np.abs(S + S.T))) / scale


def inertia_dot_error(model, q, qd, theta) -> float:
    """M_dot against the central difference of M along qd: (M(q + h qd) - M(q - h qd)) / 2h."""
    fd = (model.inertia(q + H * qd, theta) - model.inertia(q - H * qd, theta)) / (2 * H)
    return rel_err(
        model.inertia_dot(q, qd, theta),
        fd,
        floor=float(np.max(np.abs(model.inertia(q, theta)))) * 1e-3,
    )


def christoffel_cqd(model, q, qd, theta) -> np.ndarray:
    """C qd from Christoffel symbols of finite-difference dM/dq (independent of model.coriolis)."""
    n = model.n
    dM = central_diff(lambda x: model.inertia(x, theta), q)  # dM[k, j, i] = dM_kj / dq_i
    out = np.zeros(n)
    for k in range(n):
        for j in range(n):
            for i in range(n):
                c = 0.5 * (dM[k, j, i] + dM[k, i, j] - dM[i, j, k])
                out[k] += c * qd[i] * qd[j]
    return out


def coriolis_error(model, q, qd, theta) -> float:
    ref = christoffel_cqd(model, q, qd, theta)
    floor = float(np.max(np.abs(model.inertia(q, theta)))) * float(np.max(np.abs(qd))) ** 2 * 1e-3
    return rel_err(model.coriolis(q, qd, theta) @ qd, ref, floor=floor)


def rnea_reference(model, q, qd, qdd, theta) -> np.ndarray:
    """M qdd + C qd + g from the separate matrices (the base class' composition)."""
    return (
        model.inertia(q, theta) @ qdd + model.coriolis(q, qd, theta) @ qd + model.gravity(q, theta)
    )


def regressor_error(model, q, qd, qdd, theta) -> float:
    """Y theta against M qdd + C qd + g."""
    ref = rnea_reference(model, q, qd, qdd, theta)
    return rel_err(
        model.regressor(q, qd, qdd) @ theta, ref, floor=1e-300 + float(np.max(np.abs(ref)))
    )


def rnea_derivative_errors(model, q, qd, qdd, theta) -> tuple[float, float]:
    """rnea_derivatives against central differences of M qdd + C qd + g at fixed qdd."""
    dq, dqd = model.rnea_derivatives(q, qd, qdd, theta)
    fq = central_diff(lambda x: rnea_reference(model, x, qd, qdd, theta), q)
    fqd = central_diff(lambda x: rnea_reference(model, q, x, qdd, theta), qd)
    floor = float(np.max(np.abs(rnea_reference(model, q, qd, qdd, theta)))) * 1e-3 + 1e-12
    return rel_err(dq, fq, floor), rel_err(dqd, fqd, floor)


def linearization_errors(model, q, qd, tau, theta) -> dict[str, float]:
    """Every field of model.linearization against an independent computation."""
    lin = model.linearization(q, qd, tau, theta)
    M = model.inertia(q, theta)
    h = model.coriolis(q, qd, theta) @ qd + model.gravity(q, theta)
    qdd_ref = np.linalg.solve(M, tau - h)
    floor = float(np.max(np.abs(tau))) * 1e-3 + 1e-12
    out = {
        "qdd": rel_err(lin.qdd, qdd_ref),
        "forward_dynamics": rel_err(model.forward_dynamics(q, qd, tau, theta), qdd_ref),
        "Minv": float(np.max(np.abs(lin.Minv @ M - np.eye(model.n)))),
        "Minv_sym": float(np.max(np.abs(lin.Minv - lin.Minv.T))),
        "dtau_dq": rel_err(
            lin.dtau_dq,
            central_diff(lambda x: rnea_reference(model, x, qd, qdd_ref, theta), q),
            floor,
        ),
        "dtau_dqd": rel_err(
            lin.dtau_dqd,
            central_diff(lambda x: rnea_reference(model, q, x, qdd_ref, theta), qd),
            floor,
        ),
        "Y_fd": rel_err(
            lin.Y, central_diff(lambda th: rnea_reference(model, q, qd, qdd_ref, th), theta), floor
        ),
        "Y_regressor": rel_err(lin.Y, model.regressor(q, qd, qdd_ref), floor),
    }
    shapes = (lin.qdd.shape, lin.Minv.shape, lin.dtau_dq.shape, lin.dtau_dqd.shape, lin.Y.shape)
    n, p = model.n, model.n_theta
    assert shapes == ((n,), (n, n), (n, n), (n, n), (n, p)), shapes
    return out


def kinematics_errors(model, q) -> tuple[float, float]:
    """(jacobian vs central differences of fk (absolute, m/rad), fk shape check)."""
    J = model.jacobian(q)
    fd = central_diff(model.fk, q)
    return float(np.max(np.abs(J - fd))), J.shape


def gravity_error(model, q, theta) -> float:
    """g against dU/dq by central differences of potential."""
    fd = central_diff(lambda x: np.array([model.potential(x, theta)]), q)[0]
    g = model.gravity(q, theta)
    return rel_err(g, fd, floor=float(np.max(np.abs(theta))) * 1e-3)


def rk4(model, q0, qd0, theta, dt: float, steps: int):
    """Unforced frictionless plant by classic RK4; returns the energy at every step."""
    n = model.n
    zero = np.zeros(n)
    x = np.concatenate([q0, qd0]).astype(float)

    def f(x):
        return np.concatenate([x[n:], model.forward_dynamics(x[:n], x[n:], zero, theta)])

    energies = np.empty(steps + 1)
    qs = np.empty((steps + 1, n))
    energies[0] = model.energy(x[:n], x[n:], theta)
    qs[0] = x[:n]
    for k in range(steps):
        k1 = f(x)
        k2 = f(x + 0.5 * dt * k1)
        k3 = f(x + 0.5 * dt * k2)
        k4 = f(x + dt * k3)
        x = x + dt / 6.0 * (k1 + 2 * k2 + 2 * k3 + k4)
        energies[k + 1] = model.energy(x[:n], x[n:], theta)
        qs[k + 1] = x[:n]
    return energies, qs
