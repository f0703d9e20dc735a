"""Network channel models: packets in with a send stamp, out at send + delay, seeded.

- :class:`Packet`: ``seq``, ``send_time`` (s, sender clock), ``data`` (named arrays).
- :class:`Channel`: one direction; ``send(packet, t)``, ``receive(t)``, ``latest(t)`` ->
  ``(packet, age_s)``, :class:`ChannelStats`; FIFO unless ``reorder=True``.
- Delay models (``sample(t)``): :class:`ConstantDelay`, :class:`UniformDelay` (the thesis),
  :class:`NormalDelay`, :class:`TraceDelay`.
- Loss models (``lost(t)``): :class:`BernoulliLoss`, :class:`GilbertElliottLoss`.
- :func:`build_channel` / :func:`validate_channel_spec` from config dicts; :class:`Link`: forward
  (master -> slave) and backward channels with independent streams from one seed.
"""

from .channel import (DELAY_TYPES, LOSS_TYPES, Channel, ChannelStats, Link, build_channel,
                      validate_channel_spec)
from .delay import ConstantDelay, DelayModel, NormalDelay, TraceDelay, UniformDelay
from .loss import BernoulliLoss, GilbertElliottLoss, LossModel
from .packet import Packet

__all__ = [
    "Packet", "Channel", "ChannelStats", "Link", "build_channel", "validate_channel_spec",
    "DELAY_TYPES", "LOSS_TYPES",
    "DelayModel", "ConstantDelay", "UniformDelay", "NormalDelay", "TraceDelay",
    "LossModel", "BernoulliLoss", "GilbertElliottLoss",
]
