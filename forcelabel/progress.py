"""A text progress bar for a dataset run: sequences finished, frames per second, time left.

It writes to the stream it is given (default ``sys.stderr``) and nothing else. On a terminal
it redraws one line in place (``\\r``); on a file or a pipe (a log, ``make`` output, a test)
it writes one line per finished sequence, so a log reads as a history.
"""

from __future__ import annotations

import math
import sys
import time
from typing import TextIO

__all__ = ["Progress", "format_duration"]

BAR_WIDTH = 24
"""Characters of the bar itself."""
REDRAW_INTERVAL_S = 0.2
"""Shortest time between two redraws on a terminal (a fast run would flood it otherwise)."""


def format_duration(seconds: float | None) -> str:
    """``"42s"``, ``"3m05s"``, ``"2h07m"``; ``"?"`` when unknown (None or not finite)."""
    if seconds is None or not math.isfinite(seconds):
        return "?"
    s = max(0, int(round(seconds)))
    if s < 60:
        return f"{s}s"
    if s < 3600:
        return f"{s // 60}m{s % 60:02d}s"
    return f"{s // 3600}h{(s % 3600) // 60:02d}m"


class Progress:
    """Progress of a run over ``total`` sequences holding ``total_frames`` frames.

    ``update`` after every finished sequence (labelled or failed); frames/s counts labelled
    frames over the wall time since construction; the ETA divides the frames still to do by
    the rate at which frames have been *finished* (failed sequences included: a timeout costs
    time too).

    Parameters
    ----------
    total : sequences to label in this run.
    total_frames : their frames (the ETA's unit: sequences differ in length).
    stream : where to write (default ``sys.stderr``); ``stream.isatty()`` picks the style.
    title : the line's first word.
    """

    def __init__(
        self, total: int, total_frames: int, stream: TextIO | None = None, title: str = "label"
    ):
        self.total, self.total_frames = int(total), int(total_frames)
        self.stream = sys.stderr if stream is None else stream
        isatty = getattr(self.stream, "isatty", None)
        self.tty = bool(isatty and isatty())
        self.title = title
        self.start = time.monotonic()
        self.done = self.failed = 0
        self.frames_labelled = self.frames_finished = 0
        self._last_draw = 0.0
        self._drawn = False
        if self.tty:  # the empty bar at once: the first sequence may take minutes
            self.stream.write(self.line())
            self.stream.flush()
            self._drawn = True

    def message(self, text: str) -> None:
        """A line of its own (above the bar on a terminal)."""
        if self.tty and self._drawn:
            self.stream.write("\r\x1b[K")
        self.stream.write(text + "\n")
        if self.tty and self._drawn:
            self.stream.write(self.line())
        self.stream.flush()

    def update(self, name: str, state: str, frames: int) -> None:
        """One sequence finished: ``state`` ``"done"`` or ``"failed"``, ``frames`` its T."""
        if state == "done":
            self.done += 1
            self.frames_labelled += int(frames)
        else:
            self.failed += 1
        self.frames_finished += int(frames)
        now = time.monotonic()
        if self.tty:
            finished = self.done + self.failed >= self.total
            if finished or now - self._last_draw >= REDRAW_INTERVAL_S:
                self.stream.write("\r\x1b[K" + self.line())
                self._drawn, self._last_draw = True, now
        else:
            self.stream.write(f"{self.line()}  {name}: {state}\n")
        self.stream.flush()

    def rates(self) -> tuple[float, float | None]:
        """(labelled frames/s, seconds left or None while unknown)."""
        elapsed = max(time.monotonic() - self.start, 1e-9)
        fps = self.frames_labelled / elapsed
        finished_rate = self.frames_finished / elapsed
        left = max(self.total_frames - self.frames_finished, 0)
        if left == 0:
            return fps, 0.0
        return fps, (left / finished_rate if finished_rate > 0 else None)

    def line(self) -> str:
        """The bar's text, e.g. ``label [###---] 3/8 sequences (1 failed) | 41.2 frames/s |
        ETA 2m10s``."""
        n = self.done + self.failed
        filled = BAR_WIDTH if self.total == 0 else round(BAR_WIDTH * min(n / self.total, 1.0))
        bar = "#" * filled + "-" * (BAR_WIDTH - filled)
        fps, eta = self.rates()
        failed = f" ({self.failed} failed)" if self.failed else ""
        return (
            f"{self.title} [{bar}] {n}/{self.total} sequences{failed} | {fps:,.1f} frames/s | "
            f"ETA {format_duration(eta)}"
        )

    def close(self) -> None:
        """End the terminal line (nothing to do on a file)."""
        if self.tty and self._drawn:
            self.stream.write("\n")
            self.stream.flush()
            self._drawn = False
