"""Command-line programs (console_scripts): each module has a ``main(argv=None) -> int``.

- :mod:`eaob_teleop.cli.scenario`: ``eaob-scenario run|list`` (offline scenario runner).
- :mod:`eaob_teleop.cli.bench`: ``eaob-bench observer|scenario|graph|budget|all``.
- :mod:`eaob_teleop.cli.replay`: ``eaob-replay play|estimate|repair`` (recorded sessions).
- :mod:`eaob_teleop.cli.report`: ``eaob-report`` (metrics and plots of a recorded session).

:func:`guarded` is the one place that turns the errors a user can cause into one line on stderr
and an exit code (2: configuration or bag error, 130: interrupted), never a traceback.
"""

from __future__ import annotations

import sys
from collections.abc import Callable

__all__ = ["guarded"]


def guarded(prog: str, fn: Callable[[], int]) -> int:
    """``fn()``'s exit code; a BagError or ConfigError -> one line ``PROG: ...`` and 2,
    Ctrl-C -> ``PROG: interrupted`` and 130."""
    from ..bag.errors import BagError
    from ..errors import ConfigError

    try:
        return int(fn())
    except BagError as exc:
        print(f"{prog}: {exc}", file=sys.stderr)
        return 2
    except ConfigError as exc:
        print(f"{prog}: configuration error: {exc}", file=sys.stderr)
        return 2
    except KeyboardInterrupt:
        print(f"{prog}: interrupted", file=sys.stderr)
        return 130
