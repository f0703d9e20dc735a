"""Network channel models: packets in with a send stamp, out at send + delay, seeded.

- :class:`Packet`: ``seq``, ``send_time`` (s, sender clock), ``data`` (named arrays).
- :class:`Channel`: one direction; ``send(packet, t)``, ``receive(t)``, ``latest(t)`` ->
  ``(packet, age_s)``, :class:`ChannelStats`; FIFO unless ``reorder=True``.
- Delay models (``sample(t)``, ``quantile(p)``): :class:`ConstantDelay`, :class:`UniformDelay`
  (the thesis), :class:`NormalDelay` (unbounded: its stability bound is its ``bound_quantile``
  point, default 0.999), :class:`TraceDelay`.
- Loss models (``lost(t)``): :class:`BernoulliLoss`, :class:`GilbertElliottLoss`.
- :func:`build_channel` / :func:`validate_channel_spec` from config dicts; :class:`Link`: forward
  (master -> slave) and backward channels with independent streams from one seed;
  ``Link.stability_bounds()`` the (t1max, t2max) the delayed laws' stability conditions take.
"""

from .channel import (DELAY_TYPES, LOSS_TYPES, Channel, ChannelStats, Link, build_channel,
                      validate_channel_spec)
from .delay import (DEFAULT_BOUND_QUANTILE, ConstantDelay, DelayModel, NormalDelay, TraceDelay,
                    UniformDelay)
from .loss import BernoulliLoss, GilbertElliottLoss, LossModel
from .packet import Packet

__all__ = [
    "Packet", "Channel", "ChannelStats", "Link", "build_channel", "validate_channel_spec",
    "DELAY_TYPES", "LOSS_TYPES",
    "DEFAULT_BOUND_QUANTILE", "DelayModel", "ConstantDelay", "UniformDelay", "NormalDelay", "TraceDelay",
    "LossModel", "BernoulliLoss", "GilbertElliottLoss",
]
