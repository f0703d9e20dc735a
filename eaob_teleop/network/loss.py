"""Packet loss models: ``lost(t) -> bool`` for each packet sent, in send order.

As with the delay models, a :class:`~eaob_teleop.network.channel.Channel` rebinds a copy to its
own seeded stream (:meth:`LossModel.bound`); the ``rng`` argument is for use on its own.

- :class:`BernoulliLoss` independent losses with probability ``p``.
- :class:`GilbertElliottLoss` a two-state Markov chain (good G, bad B) over packets, with loss
  probability ``loss_good`` in G and ``loss_bad`` in B: bursty losses. Per packet: the packet is
  lost with the probability of the current state, then the state moves G -> B with probability
  ``p_gb`` and B -> G with ``p_bg``. Stationary P(B) = p_gb / (p_gb + p_bg); with the classic
  ``loss_good = 0, loss_bad = 1`` (Gilbert) a loss burst lasts 1 / p_bg packets on average.
"""

from __future__ import annotations

import copy

import numpy as np

from ..errors import ConfigError
from ._checks import choice, probability
from ._random import Uniform01, as_generator

__all__ = ["LossModel", "BernoulliLoss", "GilbertElliottLoss"]


class LossModel:
    """Base of the loss models (``rng``: the Generator it draws from)."""

    def __init__(self, rng=None) -> None:
        self._bind(as_generator(rng))

    def _bind(self, rng: np.random.Generator) -> None:
        self.rng = rng
        self._u = Uniform01(rng)

    def bound(self, rng: np.random.Generator) -> LossModel:
        """A copy of this model drawing from ``rng``, in its initial state."""
        other = copy.copy(self)
        other._bind(as_generator(rng))
        return other

    def lost(self, t: float) -> bool:
        """Whether the packet sent at ``t`` is lost (one call per packet, in send order)."""
        raise NotImplementedError

    @property
    def loss_rate(self) -> float:
        """The long-run fraction of packets lost."""
        raise NotImplementedError

    def spec(self) -> dict:
        """The config dict that :func:`~eaob_teleop.network.channel.build_channel` accepts."""
        raise NotImplementedError

    def __repr__(self) -> str:
        args = ", ".join(f"{k}={v!r}" for k, v in self.spec().items() if k != "type")
        return f"{type(self).__name__}({args})"


class BernoulliLoss(LossModel):
    """Each packet lost independently with probability ``p`` in [0, 1].

    Raises:
        ConfigError: ``p`` outside [0, 1] or not a number.
    """

    def __init__(self, p: float, *, rng=None) -> None:
        self.p = probability("p", p)
        super().__init__(rng)

    def lost(self, t: float) -> bool:
        return self._u() < self.p

    @property
    def loss_rate(self) -> float:
        return self.p

    def spec(self) -> dict:
        return {"type": "bernoulli", "p": self.p}


class GilbertElliottLoss(LossModel):
    """Two-state Markov (Gilbert-Elliott) loss.

    Args:
        p_gb: P(good -> bad) per packet, in [0, 1].
        p_bg: P(bad -> good) per packet, in [0, 1].
        loss_good: loss probability in the good state (default 0).
        loss_bad: loss probability in the bad state (default 1).
        initial: ``"good"`` (default) or ``"bad"``, the state of the first packet.
        rng: Generator or seed, for use outside a channel.

    Raises:
        ConfigError: a probability outside [0, 1]; ``p_gb = p_bg = 0`` (no stationary state);
            unknown ``initial``.
    """

    def __init__(self, p_gb: float, p_bg: float, loss_good: float = 0.0, loss_bad: float = 1.0,
                 *, initial: str = "good", rng=None) -> None:
        self.p_gb = probability("p_gb", p_gb)
        self.p_bg = probability("p_bg", p_bg)
        self.loss_good = probability("loss_good", loss_good)
        self.loss_bad = probability("loss_bad", loss_bad)
        if self.p_gb + self.p_bg == 0.0:
            raise ConfigError("p_bg", "p_gb and p_bg both 0: the chain never moves", p_bg)
        self.initial = choice("initial", initial, ("good", "bad"))
        super().__init__(rng)

    def _bind(self, rng) -> None:
        super()._bind(rng)
        self.bad = self.initial == "bad"

    def lost(self, t: float) -> bool:
        u = self._u
        if self.bad:
            out = self.loss_bad > 0.0 and u() < self.loss_bad
            if u() < self.p_bg:
                self.bad = False
        else:
            out = self.loss_good > 0.0 and u() < self.loss_good
            if u() < self.p_gb:
                self.bad = True
        return out

    @property
    def stationary_bad(self) -> float:
        """Stationary P(bad) = p_gb / (p_gb + p_bg)."""
        return self.p_gb / (self.p_gb + self.p_bg)

    @property
    def loss_rate(self) -> float:
        """Stationary loss rate pi_G loss_good + pi_B loss_bad."""
        pb = self.stationary_bad
        return (1.0 - pb) * self.loss_good + pb * self.loss_bad

    @property
    def mean_burst_length(self) -> float:
        """Mean length (packets) of a run of consecutive losses, stationary:
        P(L) / (P(L) - P(L_k, L_k+1)), with P(L_k, L_k+1) = sum_s,s' pi_s l_s T_ss' l_s'.
        For loss_good = 0, loss_bad = 1 this is 1 / p_bg."""
        pb = self.stationary_bad
        pi = np.array([1.0 - pb, pb])
        lv = np.array([self.loss_good, self.loss_bad])
        T = np.array([[1.0 - self.p_gb, self.p_gb], [self.p_bg, 1.0 - self.p_bg]])
        p_l = float(pi @ lv)
        p_ll = float((pi * lv) @ T @ lv)
        return p_l / (p_l - p_ll) if p_l > p_ll else float("inf")

    def spec(self) -> dict:
        return {"type": "gilbert_elliott", "p_gb": self.p_gb, "p_bg": self.p_bg,
                "loss_good": self.loss_good, "loss_bad": self.loss_bad, "initial": self.initial}
