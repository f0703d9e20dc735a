"""The value type a channel carries: a sequence number, the sender's send stamp and named arrays.

The teleoperation packet of DESIGN.md (seq, send stamp, q, qd, qdd, torque) is one use; the channel
only reads ``seq`` and ``send_time``, so the payload stays generic (``data: dict[str, ndarray]``).
"""

from __future__ import annotations

from dataclasses import dataclass, field

import numpy as np

__all__ = ["Packet"]


@dataclass(frozen=True, slots=True, eq=False)
class Packet:
    """One message through a :class:`~eaob_teleop.network.channel.Channel`.

    Attributes:
        seq: sender's sequence number (increasing by one per packet sent); the receiver's
            "newest" packet is the one with the highest ``seq`` delivered so far.
        send_time: send stamp in s on the sender's clock; the receiver's age of the packet at time
            ``t`` is ``t - send_time``.
        data: named payload arrays, e.g. ``{"q": (n,), "qd": (n,), "qdd": (n,), "torque": (n,)}``.

    The channel never copies the payload, and a duplicated packet is the same object delivered
    twice: treat the arrays as read-only once sent (:meth:`make` copies its inputs).
    """

    seq: int
    send_time: float
    data: dict[str, np.ndarray] = field(default_factory=dict)

    @classmethod
    def make(cls, seq: int, send_time: float, **arrays) -> Packet:
        """A packet with float copies of ``arrays`` (``Packet.make(3, 0.003, q=q, qd=qd)``)."""
        return cls(int(seq), float(send_time),
                   {k: np.array(v, dtype=float) for k, v in arrays.items()})

    def __getitem__(self, name: str) -> np.ndarray:
        """``packet["q"]`` is ``packet.data["q"]``."""
        return self.data[name]

    def __eq__(self, other: object) -> bool:
        """Equal seq, send_time, payload names and array values (exact)."""
        if not isinstance(other, Packet):
            return NotImplemented
        return (self.seq == other.seq and self.send_time == other.send_time
                and self.data.keys() == other.data.keys()
                and all(np.array_equal(v, other.data[k]) for k, v in self.data.items()))

    __hash__ = None  # mutable payload arrays
