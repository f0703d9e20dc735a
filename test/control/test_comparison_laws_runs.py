"""The comparison laws and seed 001's in the offline runner on the thesis' own scenarios, with
the IEAOB (or KFSO) estimates: passive where their theory says so, measured by a passivity
observer, and stable on the thesis 4.5.4 delays.

- TDPA: the (7.5) observer of the controllers + channel two-port (eaob-compare's
  ``channel_energy``) and the law's own per-port observers stay >= -tol over a run with random
  delays (uniform 50-350 ms and 100-1000 ms, held 0.1 s), the per-port ones up to what the
  damper's cap leaves for later (1e-3 J); its PC acts.
- wave variables: the wave channel's energy, from the waves each side actually used
  (``1/2 (u_m^2 - v_m^2)`` in at the master, ``1/2 (u_s^2 - v_s^2)`` out at the slave), stays
  >= -tol under a constant delay (Niemeyer & Slotine's theorem; the slave rebuilds u through
  (3.9), so tol covers that rebuild: measured -1.1e-4 J against ~1.5 J through the channel).
- seed 001 PD + passivity in the direct form (7.6) with Kdiss by (7.8): the (7.5) observer
  stays >= -tol under a constant delay (the seed's assumption).
- each of wave, TDPA, PD + passivity and the acceleration law: stable on
  thesis_4_5_4_small_delay's and _large_delay's channels (short runs).
"""

from __future__ import annotations

import numpy as np
import pytest

from eaob_teleop.cli._compare import channel_energy
from eaob_teleop.run.bilateral import run_bilateral
from eaob_teleop.scenario import assemble as A
from eaob_teleop.scenario import load_scenario

TDPA = "controller={type: tdpa, K: [0.9, 0.9], P: [1.4, 0.9]}"
WAVE = "controller={type: wave_variables, b: [2.0, 2.0], Kp: [5.0, 5.0], wave_cutoff: 30.0}"
PPD = "controller={type: passivity_pd, form: direct, Kp: [1.4, 0.9], Kd: [0.5, 0.5]}"
ACC = ("controller={type: acceleration_bilateral, Kp: [25.0, 25.0], Kv: [10.0, 10.0], "
       "Kf: [1.0, 1.0], D: [2.0, 2.0]}")
CONST = "channel={forward: {delay: 0.2}, backward: {delay: 0.2}}"
TOL = 1e-6


def _run(name, *overrides, record=None):
    """run_bilateral on ``name`` with overrides; ``record(side, law, t)`` after every torque."""
    real = A.build_law

    def wrapped(cfg, side, model, link=None):
        law = real(cfg, side, model, link)
        if record is not None:
            f = law.torque

            def torque(est, remote, t):
                tau = f(est, remote, t)
                record(side, law, t)
                return tau

            law.torque = torque
        return law

    mp = pytest.MonkeyPatch()
    mp.setattr(A, "build_law", wrapped)
    try:
        return run_bilateral(load_scenario(name, overrides=list(overrides)), progress=False)
    finally:
        mp.undo()


@pytest.mark.parametrize("name", ["thesis_4_5_4_small_delay", "thesis_4_5_4_large_delay"])
def test_tdpa_is_passive_with_random_delays(name):
    low = {"master": 0.0, "slave": 0.0}

    def record(side, law, t):
        low[side] = min(low[side], law.energy)

    r = _run(name, TDPA, "duration_s=6", record=record)
    assert r.stable, r.failure
    _, E = channel_energy(r)
    assert E.min() >= -TOL, E.min()
    # the per-port observers: the PC's damper is capped (alpha_max, half the sampled-data
    # bound), so at a low velocity it cannot take a deficit out at once (measured -1.8e-4 J on
    # the master with 100-1000 ms delays, taken out on the next steps)
    assert min(low.values()) >= -1e-3, low
    for s in ("master", "slave"):
        assert r.laws[s].energy >= -1e-3
    assert sum(r.laws[s].pc_steps for s in ("master", "slave")) > 0      # the PC acted


def test_wave_channel_is_passive_with_a_constant_delay():
    waves = {"master": [], "slave": []}

    def record(side, law, t):
        if law.engaged and law.wave_in is not None:
            waves[side].append((law.wave_in.copy(), law.wave_out.copy()))

    r = _run("thesis_4_5_4_small_delay", WAVE, CONST, "duration_s=6", record=record)
    assert r.stable, r.failure
    dt = r.scenario.dt
    p_in = np.array([0.5 * float(u @ u - v @ v) for v, u in waves["master"]])    # in at master
    p_out = np.array([0.5 * float(u @ u - v @ v) for u, v in waves["slave"]])    # out at slave
    n = min(len(p_in), len(p_out))
    assert n > 1000
    E = np.cumsum(p_in[:n] - p_out[:n]) * dt
    assert E.min() >= -1e-3, E.min()
    assert E[-1] > 0.1                               # energy went through and was stored / lost


def test_seed_001_pd_passivity_is_passive_with_a_constant_delay():
    r = _run("thesis_4_5_4_small_delay", PPD, CONST, "duration_s=6")
    assert r.stable, r.failure
    assert r.laws["master"].stability_warnings == []                 # (7.7) holds with (7.8)
    _, E = channel_energy(r)
    assert E.min() >= -TOL, E.min()


@pytest.mark.parametrize("law", [WAVE, TDPA, PPD, ACC], ids=["wave", "tdpa", "passivity_pd",
                                                            "acceleration"])
@pytest.mark.parametrize("name", ["thesis_4_5_4_small_delay", "thesis_4_5_4_large_delay"])
def test_stable_on_the_thesis_4_5_4_delays(law, name):
    r = _run(name, law, "duration_s=4")
    assert r.stable, r.failure
    assert max(np.abs(r.loops[s].arrays["q"]).max() for s in ("master", "slave")) < 3.0
