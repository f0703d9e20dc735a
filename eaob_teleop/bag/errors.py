"""Error types of :mod:`eaob_teleop.bag`.

Every error subclasses :class:`BagError`, itself a :class:`ValueError` (and an
:class:`~eaob_teleop.errors.EaobError`), so a caller that only knows the builtins still catches
it. Low-level failures of the MCAP / YAML / CDR libraries are turned into one of these at the
boundary, with a message that names the file, topic or value at fault; a user never sees a raw
traceback from a damaged bag.
"""

from __future__ import annotations

from ..errors import EaobError

__all__ = [
    "BagError", "BagNotFoundError", "BagIncompleteError", "BagCorruptError", "BagMetadataError",
    "BagWriteError", "SchemaError",
]


class BagError(EaobError, ValueError):
    """Base of every bag error."""


class BagNotFoundError(BagError):
    """The bag directory, its MCAP file or its metadata.yaml does not exist."""


class BagIncompleteError(BagError):
    """The MCAP file has no footer / summary: its writer was killed or is still writing.

    ``eaob_teleop.bag.repair`` (or ``BagReader(..., allow_incomplete=True)``) recovers every
    message up to the last complete chunk.
    """


class BagCorruptError(BagError):
    """The file is not MCAP, or a record, chunk CRC or compressed payload is damaged."""


class BagMetadataError(BagError):
    """metadata.yaml is not valid rosbag2 metadata (or does not match the MCAP file)."""


class BagWriteError(BagError):
    """A write was refused: unknown topic, bad time stamp, bad message, closed writer, ..."""


class SchemaError(BagError):
    """A message type could not be resolved to a .msg definition through the ament index."""
