"""Time-domain passivity (TDPA) for a delayed channel on top of the P+d / position-force law
(:mod:`.delayed_force_position`, thesis (4.27)): a passivity observer (PO) per port and a
passivity controller (PC, a variable damper) that dissipates what the observer finds created.

Sources: Hannaford & Ryu, "Time-domain passivity control of haptic interfaces", IEEE TRA 18(1),
2002 (PO, PC); Ryu & Preusche, "Stable bilateral control of teleoperators under time-varying
communication delay: time domain passivity approach", ICRA 2007 (the energy split into input
and output and the delayed observer per side). The two-port observed is the controllers plus
the channel, the network of seed 001 (7.4)-(7.5): its power into device i is
``p_i = tau_i . qd_i``, ``tau_i`` the control torque beyond gravity and friction compensation and
beyond the local damping ``-K qd_i`` (which stays on the device side, always passive).

Energies (per side i, the remote side j)::

    E_i^out(k) = sum_l max(p_i(l), 0) dt,   E_i^in(k) = sum_l max(-p_i(l), 0) dt        (split)
    W_i(k)     = E_j^in(t_k - T_j(t_k)) - E_i^out(k)                                      (PO)

passive if W_i >= 0 on both sides (what leaves at i entered at j earlier; Ryu & Preusche: the
sufficient condition of the split). E_j^in is integrated at side i over the received packets'
send stamps sigma: at every new packet ``E_j^in += max(-p_j, 0) (sigma - sigma_prev)``, with
``p_j = qd_j . (tau_r + K_j qd_j)``, ``tau_r = M qdd + C qd + te`` of the packet (3.9)
(:func:`._ports.remote_control_torque`: the packet carries no energy, so the sender's power is
rebuilt from its own dynamics; the remote PC's dissipation then counts as remote input, which
keeps the network passive but makes that dissipation a transfer).

PC (impedance port, a damper in parallel): with the law's coupling torque tau^0 and
``p^0 = tau^0 . qd_i``, the torque is ``tau = tau^0 - alpha qd_i`` with::

    alpha = max(0, p^0 - max(W_i(k-1), 0) / dt) / |qd_i|^2     if W_i(k-1) - p^0 dt < 0  (PC)
    alpha = 0                                                  otherwise

(capped at ``alpha_max``; a deficit left by the cap stays in W and is dissipated later), so the
observer ends every step at ``W_i >= 0`` when the cap does not bind. The PC never acts while the
observed energy covers the step's output.

T_c = g(q_hat) [+ T_f_hat] - K qd_hat + tau^0 - alpha qd_hat, tau^0 the P (and reflection)
terms of the wrapped law.

What is not observed: the gravity and friction compensation with the estimated model lies
outside the two-port, so energy a wrong friction estimate injects is not seen by the PO (on the
10x stiff wall of config/compare/stiff_wall.yaml this is what diverges with the IEAOB's moving
slave friction estimate; ``compensate_friction: false`` stays stable).

Stability checks (warnings): the sampled-data damping bound (K + alpha_max) dt / lambda_min(M)
< 1; no delay bound is needed (the PC enforces passivity for any delay).
"""

from __future__ import annotations

import numpy as np

from ._common import BilateralLaw, RemoteSample, _number, fmt, min_inertia_eigenvalue
from ._ports import remote_control_torque
from .delayed_force_position import DelayedForcePosition

__all__ = ["TimeDomainPassivity"]


class TimeDomainPassivity(BilateralLaw):
    """TDPA (PO + PC) on the P+d law of :mod:`.delayed_force_position`, one side.

    Args:
        model: this side's assumed model.
        side: ``"master"`` or ``"slave"``.
        K, P: the wrapped law's velocity and position gains of this side.
        variant: the wrapped law's ``"pd"`` (default) or ``"pd_reflection"``.
        remote_K: the other side's K (its damping is taken out of its rebuilt port power);
            default K.
        alpha_max: the PC's largest damping (N m s/rad); default half the sampled-data bound,
            ``0.5 lambda_min(M) / dt - K``, at least 0.
        compensate_friction, reflection_gain: as the wrapped law.
        dt: the control period (s) the energies are integrated with (default 1e-3 s, one call
            per sample).
        delay_bounds, max_age_s, safe_damping, tau_max, prefix: see :class:`BilateralLaw`; the
            safe damping defaults to K.

    Attributes:
        energy: the observer's W_i after the last step (J).
        alpha: the PC's last damping (N m s/rad).
        dissipated: the energy the PC dissipated so far (J).
        e_out, e_in, e_remote_in, e_remote_out: the split energies (J).

    Raises:
        ConfigError: an invalid gain or option, naming its key.
    """

    name = "tdpa"

    def __init__(self, model, side: str, K, P, *, variant: str = "pd", remote_K=None,
                 alpha_max=None, compensate_friction: bool = True, reflection_gain: float = 1.0,
                 dt: float = 1e-3, delay_bounds=None, max_age_s=None, safe_damping=None,
                 tau_max=None, prefix: str = "") -> None:
        super().__init__(model, side, delay_bounds=delay_bounds, max_age_s=max_age_s,
                         safe_damping=safe_damping, tau_max=tau_max, prefix=prefix)
        if variant not in ("pd", "pd_reflection"):
            from ..errors import ConfigError
            raise ConfigError(f"{prefix}.variant" if prefix else "variant",
                              "expected one of pd, pd_reflection", variant)
        # the wrapped law without delay bounds: its Theorem 4.2 check is not this law's condition
        self.core = DelayedForcePosition(model, side, K, P, variant=variant,
                                         compensate_friction=compensate_friction,
                                         reflection_gain=reflection_gain, dt=dt, prefix=prefix)
        self.variant = variant
        self.K, self.P = self.core.K, self.core.P
        self.compensate_friction = bool(compensate_friction)
        self.remote_K = self.K.copy() if remote_K is None else self._gain("remote_K", remote_K)
        self.dt = _number("dt", dt, prefix=prefix, minimum=0.0, strict=True)
        self._m_min, self._q_min = min_inertia_eigenvalue(model)
        k_max = float(np.linalg.eigvalsh(self.K)[-1])
        self.alpha_max = (max(0.0, 0.5 * self._m_min / self.dt - k_max) if alpha_max is None
                          else _number("alpha_max", alpha_max, prefix=prefix, minimum=0.0))
        self._finish()

    def default_safe_damping(self) -> np.ndarray:
        return self.K.copy()

    def reset(self) -> None:
        self.e_out = self.e_in = 0.0
        self.e_remote_in = self.e_remote_out = 0.0
        self.dissipated = 0.0
        self.energy = 0.0
        self.alpha = 0.0
        self.pc_steps = 0
        self._sigma = None
        self._t_last = None

    def stability_conditions(self) -> list[str]:
        k_max = float(np.linalg.eigvalsh(self.K)[-1])
        a = (k_max + self.alpha_max) * self.dt / self._m_min
        if a >= 1.0:
            return [f"sampled-data damping bound: (K + alpha_max) dt / lambda_min(M) = "
                    f"({k_max:.6g} + {self.alpha_max:.6g}) * {self.dt:.6g} / {self._m_min:.6g} "
                    f"= {a:.4g} >= 1 (lambda_min at q = {fmt(self._q_min)})"]
        return []

    # --- the observer -------------------------------------------------------------------------
    def observe_remote(self, remote: RemoteSample, t: float) -> None:
        """Add the remote port's energy up to the packet's send stamp (PO, remote side)."""
        # the send stamp in periods (an integer: the runner's and the graph's float stamps
        # differ in the last bits, the sample index does not)
        sigma = int(round((t - remote.age_s) / self.dt))
        if self._sigma is None:
            self._sigma = sigma
            return
        if sigma <= self._sigma:             # the same packet (or an older one): nothing new
            return
        d = (sigma - self._sigma) * self.dt
        tau_r = remote_control_torque(self.model, remote) + self.remote_K @ remote.qd
        p = float(remote.qd @ tau_r)          # power into the remote device from the network
        if p > 0.0:
            self.e_remote_out += p * d
        else:
            self.e_remote_in -= p * d
        self._sigma = sigma

    def _torque(self, est, remote: RemoteSample, t: float) -> np.ndarray:
        new_step = self._t_last is None or t > self._t_last
        dt = self.dt                          # the period, not t - t_last: runner = graph, bit for bit
        base = self.core._torque(est, remote, t)
        g = self.model.gravity(est.q, est.theta)
        comp = g + est.tf if self.compensate_friction else g
        damping = -self.K @ est.qd
        tau0 = base - comp - damping                         # the coupling port torque
        if not new_step:                                     # the same sample again
            return base - self.alpha * est.qd
        self.observe_remote(remote, t)
        qd = np.asarray(est.qd, dtype=float)
        p0 = float(tau0 @ qd)
        w_prev = self.e_remote_in - self.e_out
        alpha = 0.0
        v2 = float(qd @ qd)
        if w_prev - max(p0, 0.0) * dt < 0.0 and p0 > 0.0 and v2 > 0.0:       # (PC)
            alpha = min(self.alpha_max, (p0 - max(w_prev, 0.0) / dt) / v2)
            self.pc_steps += 1
        p = p0 - alpha * v2
        if p > 0.0:
            self.e_out += p * dt
        else:
            self.e_in -= p * dt
        self.dissipated += alpha * v2 * dt
        self.alpha = alpha
        self.energy = self.e_remote_in - self.e_out
        self._t_last = t
        return base - alpha * qd
