"""A progress bar on stderr for long runs (only on a terminal unless forced)."""

from __future__ import annotations

import math
import sys
import time

__all__ = ["ProgressBar"]


class ProgressBar:
    """A one-line textual progress bar on a stream (stderr), no dependency.

    Args:
        total: total units of work (samples over all loops).
        enabled: True (draw when the stream is a TTY), "force" (always), False (never).
        stream: where to draw.
        delay_s: draw only once the run has taken this long (short runs stay silent).
    """

    def __init__(self, total: int, enabled=True, stream=None, delay_s: float = 1.5, width: int = 30) -> None:
        self.stream = stream if stream is not None else sys.stderr
        if enabled == "force" or enabled == "always":
            self.enabled = True
        elif enabled:
            isatty = getattr(self.stream, "isatty", None)
            self.enabled = bool(isatty and isatty())
        else:
            self.enabled = False
        self.total = max(int(total), 1)
        self.done = 0
        self.delay_s = float(delay_s)
        self.width = width
        self.t0 = time.perf_counter()
        self._last_draw = 0.0
        self._drawn = False

    def update(self, done: int, label: str = "") -> None:
        self.done = done
        if not self.enabled:
            return
        now = time.perf_counter()
        elapsed = now - self.t0
        if elapsed < self.delay_s or now - self._last_draw < 0.1:
            return
        self._last_draw = now
        frac = min(self.done / self.total, 1.0)
        fill = int(round(frac * self.width))
        eta = elapsed * (1.0 - frac) / frac if frac > 0 else float("nan")
        eta_txt = f"{eta:5.0f} s" if math.isfinite(eta) else "    ? s"
        self.stream.write(f"\r[{'#' * fill}{'-' * (self.width - fill)}] {100 * frac:5.1f}%  "
                          f"eta {eta_txt}  {label:<24.24s}")
        self.stream.flush()
        self._drawn = True

    def close(self) -> None:
        if self._drawn:
            self.stream.write("\r" + " " * (self.width + 60) + "\r")
            self.stream.flush()
