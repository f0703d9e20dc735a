"""Wave-variable teleoperation (Niemeyer & Slotine, "Stable adaptive teleoperation", IEEE J.
Oceanic Eng. 16(1), 1991; "Telemanipulation with time delays", IJRR 23(9), 2004) on the sides'
estimators: no force or velocity sensor, every port variable is an estimate.

Wave transformation with the characteristic impedance b (N m s/rad), per joint::

    u = (b qd + F) / sqrt(2 b),   v = (b qd - F) / sqrt(2 b)                          (NS 1)
    F qd = (u^2 - v^2) / 2                        (the power through the port)        (NS 2)

u travels master -> slave, v slave -> master; each delay line is lossless for waves, so the
channel stores energy and never creates it, for any constant delay (NS 1991, Theorem 1).

- Master (impedance port: velocity in, force out). From the slave's packet its wave
  ``v_m = (b qd_s - te_s) / sqrt(2 b)`` (the slave's port pair is its estimated velocity and the
  environment's estimated torque T_e_hat = te_s), low-pass filtered (``wave_cutoff``, wave
  filtering, NS 2004 sec. 4); the channel's force on the master port is
  ``F_m = b qd_m - sqrt(2 b) v_m`` and the master is driven against it::

      T_m = g(q_m) [+ T_f,m] - F_m

- Slave (admittance port: force in, velocity out). The master's wave
  ``u_s = (b qd_m + F_m) / sqrt(2 b)`` is rebuilt from the master's packet: F_m is the master's
  control torque beyond its compensation, by (3.9) ``F_m = -(M qdd + C qd + te)_m``
  (:func:`._ports.remote_control_torque`; ``remote_force="hand"``: the quasi-static
  ``F_m = -te_m = T_h_hat``). Filtered as on the master, it gives the slave's velocity command and,
  integrated, its position command; a PD velocity servo tracks them::

      qd_sd = (sqrt(2 b) u_s - te_s) / b   [+ drift_gain (q_m(t - t1) - q_sd)]
      q_sd  = integral of qd_sd (from q_s at engagement)
      T_s   = g(q_s) [+ T_f,s] + Kv (qd_sd - qd_s) + Kp (q_sd - q_s)

With no delay and no filter the master feels ``F_m = b (qd_m - qd_s) + te_s``: a damper b
between the two velocities plus the environment's torque (the closed-form coupling the tests
check), and the slave's command is ``qd_sd = (b qd_m + F_m - te_s) / b``.

Why the rebuilt u: the packet (TeleopPacket) carries q, qd, qdd and te, not a wave; the master's
own wave depends on the slave wave it held, which the slave does not know. Rebuilding through
(3.9) is exact up to the one-sample lag of the IEAOB's qdd and the theta it assumes (nominal).
Position drift (wave reflections, lost packets) is not corrected unless ``drift_gain`` > 0, a
position feedback outside the wave theory.

Stability checks (warnings): b > 0; the sampled-data damping bound b dt / lambda_min(M) < 1
(master) and Kv dt / lambda_min(M) < 1 (slave), as in :mod:`.delayed_force_position`. The
channel is passive for any constant delay (no delay bound is needed); a time-varying delay is
not covered by the theorem.
"""

from __future__ import annotations

import numpy as np

from ._common import BilateralLaw, RemoteSample, _choice, _number, fmt, min_inertia_eigenvalue
from ._ports import WaveFilter, remote_control_torque

__all__ = ["WaveVariables"]


class WaveVariables(BilateralLaw):
    """Wave variables with impedance b, wave filtering and estimated port variables, one side.

    Args:
        model: this side's assumed model.
        side: ``"master"`` (impedance port) or ``"slave"`` (admittance port, velocity servo).
        b: characteristic wave impedance, N m s/rad (scalar or n values, > 0).
        Kp, Kv: the slave's position and velocity servo gains (N m/rad, N m s/rad); unused on
            the master. Default Kv = b, Kp = 0.
        wave_cutoff: cut-off of the first-order wave filter (rad/s), None: no filter.
        remote_force: how the slave rebuilds the master's port force, ``"dynamics"`` (3.9,
            default) or ``"hand"`` (``-te_m``).
        drift_gain: the slave's position-drift correction (1/s, default 0: the pure wave law).
        compensate_friction: add T_f_hat (default True).
        dt: the control period (s) for the wave filter and the sampled-data check.
        delay_bounds, max_age_s, safe_damping, tau_max, prefix: see :class:`BilateralLaw`; the
            safe damping defaults to b (master) or Kv (slave).

    Raises:
        ConfigError: an invalid gain or option, naming its key.
    """

    name = "wave_variables"

    def __init__(self, model, side: str, b, *, Kp=0.0, Kv=None, wave_cutoff=None,
                 remote_force: str = "dynamics", drift_gain: float = 0.0,
                 compensate_friction: bool = True, dt: float = 1e-3, delay_bounds=None,
                 max_age_s=None, safe_damping=None, tau_max=None, prefix: str = "") -> None:
        super().__init__(model, side, delay_bounds=delay_bounds, max_age_s=max_age_s,
                         safe_damping=safe_damping, tau_max=tau_max, prefix=prefix)
        self.B = self._gain("b", b)
        self.b = np.diag(self.B).copy()
        self.Kp = self._gain("Kp", Kp)
        self.Kv = self._gain("Kv", self.b if Kv is None else Kv)
        self.dt = _number("dt", dt, prefix=prefix, minimum=0.0, strict=True)
        self.wave_cutoff = _number("wave_cutoff", wave_cutoff, prefix=prefix, minimum=0.0,
                                   strict=True, allow_none=True)
        self.remote_force = _choice("remote_force", remote_force, ("dynamics", "hand"),
                                    prefix=prefix)
        self.drift_gain = _number("drift_gain", drift_gain, prefix=prefix, minimum=0.0)
        self.compensate_friction = bool(compensate_friction)
        self._filter = WaveFilter(self.wave_cutoff, self.dt)
        self._finish()

    # --- construction -------------------------------------------------------------------------
    def default_safe_damping(self) -> np.ndarray:
        return self.B.copy() if self.is_master else self.Kv.copy()

    def reset(self) -> None:
        if getattr(self, "_filter", None) is not None:
            self._filter.reset()
        self._q_sd = None
        self._t_last = None
        #: the last waves: received (filtered) and sent (what this side's port gives back)
        self.wave_in = None
        self.wave_out = None

    def stability_conditions(self) -> list[str]:
        out = []
        if np.any(self.b <= 0.0):
            out.append(f"the wave impedance b must be > 0: b = {fmt(self.b)}")
        m_min, q_at = min_inertia_eigenvalue(self.model)
        name, G = ("b", self.B) if self.is_master else ("Kv", self.Kv)
        a = float(np.linalg.eigvalsh(G)[-1]) * self.dt / m_min
        if a >= 1.0:
            out.append(f"sampled-data damping bound: {name} dt / lambda_min(M) = {a:.4g} >= 1 "
                       f"(lambda_min = {m_min:.6g} at q = {fmt(q_at)})")
        return out

    # --- waves --------------------------------------------------------------------------------
    def slave_wave(self, qd_s, te_s) -> np.ndarray:
        """v = (b qd_s - F_s) / sqrt(2 b) with F_s = T_e_hat (NS 1)."""
        return (self.b * np.asarray(qd_s) - np.asarray(te_s)) / np.sqrt(2.0 * self.b)

    def master_force(self, remote: RemoteSample) -> np.ndarray:
        """The master's port force F_m from its packet: (3.9) or the quasi-static -te_m."""
        if self.remote_force == "hand":
            return -remote.torque
        return -remote_control_torque(self.model, remote)

    def _no_remote(self, est, t: float) -> None:
        self._q_sd = None
        self._t_last = None
        self._filter.reset()

    def _torque(self, est, remote: RemoteSample, t: float) -> np.ndarray:
        g = self.model.gravity(est.q, est.theta)
        comp = g + est.tf if self.compensate_friction else g
        s2b = np.sqrt(2.0 * self.b)
        new_step = self._t_last is None or t > self._t_last
        if self.is_master:
            v_m = self._filter(self.slave_wave(remote.qd, remote.torque), t)
            F_m = self.b * est.qd - s2b * v_m                          # (NS 1) solved for F
            self.wave_in, self.wave_out = v_m, (self.b * est.qd + F_m) / s2b
            self._t_last = t
            return comp - F_m
        u_s = self._filter((self.b * remote.qd + self.master_force(remote)) / s2b, t)
        qd_sd = (s2b * u_s - est.te) / self.b                          # (NS 1) solved for qd
        if self._q_sd is None:
            self._q_sd = np.array(est.q, dtype=float)
        if self.drift_gain > 0.0:
            qd_sd = qd_sd + self.drift_gain * (remote.q - self._q_sd)
        if new_step and self._t_last is not None:
            self._q_sd = self._q_sd + qd_sd * self.dt      # one period per sample
        self.wave_in, self.wave_out = u_s, self.slave_wave(est.qd, est.te)
        self._t_last = t
        return comp + self.Kv @ (qd_sd - est.qd) + self.Kp @ (self._q_sd - est.q)

