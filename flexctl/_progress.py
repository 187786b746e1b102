"""Progress on the terminal, the one bar of every command: stage bars and counted items.

A :class:`Progress` shows either or both of

* stage bars (:meth:`Progress.stage`, the report and the ``reduce`` / ``converge`` commands):
  one line per stage with its steps and elapsed time, drawn only on a terminal; while a stage
  runs, a background thread redraws its line a few times a second so that the elapsed time
  keeps moving during one long computation;
* a count of finished items (:meth:`Progress.update`, sweeps and tuning): completed, failed
  and remaining items with their rate and the time left, redrawn in place on a terminal and
  printed as a line at most every ``interval`` seconds elsewhere (logs, CI).

Nothing is written when ``quiet`` is set.
"""
from __future__ import annotations

import sys
import threading
import time
from contextlib import contextmanager
from typing import IO, Iterator

__all__ = ["Progress", "StageBar"]

_WIDTH = 24


class StageBar:
    """The bar of one running stage; :meth:`advance` moves it by ``n`` of ``total`` steps."""

    def __init__(self, progress: "Progress", label: str, total: int):
        self.progress, self.label, self.total = progress, label, max(int(total), 1)
        self.done = 0
        self.note = ""
        self.t0 = time.perf_counter()

    def advance(self, n: int = 1, note: str = "") -> None:
        """Move the bar ``n`` steps on, with an optional ``note`` after it."""
        self.done = min(self.done + n, self.total)
        if note:
            self.note = note
        self.progress._draw(self)

    @property
    def elapsed(self) -> float:
        """Seconds since the stage started."""
        return time.perf_counter() - self.t0

    def line(self, final: str | None = None) -> str:
        """The stage's line: its bar while it runs, ``final`` (``done``, ...) when it ended."""
        if final is not None:
            return f"{self.label:<36} {final:<10} {self.elapsed:7.1f} s"
        filled = int(round(_WIDTH * self.done / self.total))
        spin = "|/-\\"[int(self.elapsed * 4) % 4] if self.done < self.total else " "
        bar = "#" * filled + spin * (filled < _WIDTH) + "." * max(_WIDTH - filled - 1, 0)
        return f"{self.label:<36} [{bar[:_WIDTH]}] {self.done}/{self.total} {self.elapsed:7.1f} s {self.note}"


class Progress:
    """Progress on ``stream`` (default stderr).

    Parameters
    ----------
    total : int
        Items to count with :meth:`update` in this session (finished ones already skipped);
        0 when only stages are shown.
    skipped : int
        Items found finished before (a resumed sweep).
    quiet : bool
        Never write.
    stream : file, optional
        Output stream; stage bars are drawn only when ``stream.isatty()``.
    interval : float
        Off a terminal: least time (s) between two count lines.
    width : int
        Characters of the count bar.
    unit : str
        What is counted, in the rate (``samples/s``).

    Examples
    --------
    >>> import io
    >>> buf = io.StringIO()
    >>> p = Progress(2, stream=buf, interval=0.0)
    >>> p.update("ok", True)
    >>> buf.getvalue().split("|")[0]
    '[###############...............] 1/2: 1 completed (1 pass), 0 failed, 1 remaining '
    """

    def __init__(self, total: int = 0, skipped: int = 0, *, quiet: bool = False, stream: IO[str] | None = None,
                 interval: float = 5.0, width: int = 30, unit: str = "samples"):
        self.stream = sys.stderr if stream is None else stream
        self.tty = bool(getattr(self.stream, "isatty", lambda: False)())
        self.quiet = bool(quiet)
        self.enabled = not self.quiet and self.tty
        self._lock = threading.Lock()
        self.total, self.skipped, self.unit = total, skipped, unit
        self.interval, self.width = interval, width
        self.completed = self.failed = self.passed = 0
        self.t0 = time.perf_counter()
        self._last = -1e9

    # -- stages ------------------------------------------------------------------------------
    def _draw(self, bar: StageBar, final: str | None = None) -> None:
        if not self.enabled:
            return
        with self._lock:
            end = "\n" if final is not None else ""
            self.stream.write("\r\x1b[2K" + bar.line(final) + end)
            self.stream.flush()

    @contextmanager
    def stage(self, label: str, total: int = 1) -> Iterator[StageBar]:
        """Context of one stage; the bar ends with ``done``, ``cached``, ``skipped``
        (the bar's last note) or ``failed``."""
        bar = StageBar(self, label, total)
        stop = threading.Event()
        ticker = None
        if self.enabled:
            def tick() -> None:
                while not stop.wait(0.25):
                    self._draw(bar)
            ticker = threading.Thread(target=tick, daemon=True)
            ticker.start()
        final = "failed"
        try:
            yield bar
            final = bar.note if bar.note in ("cached", "skipped") else "done"
        finally:
            stop.set()
            if ticker is not None:
                ticker.join()
            self._draw(bar, final)

    def message(self, text: str) -> None:
        """One line (terminal only)."""
        if self.enabled:
            with self._lock:
                self.stream.write("\r\x1b[2K" + text + "\n")
                self.stream.flush()

    # -- counted items -----------------------------------------------------------------------
    @property
    def remaining(self) -> int:
        """Items not finished yet."""
        return self.total - self.completed - self.failed

    def update(self, status: str, passed: bool | None) -> None:
        """Count one finished item (``status`` ``"ok"`` or ``"failed"``; ``passed`` its verdict)."""
        if status == "failed":
            self.failed += 1
        else:
            self.completed += 1
            self.passed += bool(passed)
        now = time.perf_counter()
        if self.tty or now - self._last >= self.interval or self.remaining == 0:
            self._last = now
            self.draw(final=False)

    def line(self) -> str:
        """The count line: bar, finished of total, completed (passed), failed, remaining, rate, time left."""
        done = self.completed + self.failed
        frac = done / self.total if self.total else 1.0
        n = int(round(frac * self.width))
        dt = time.perf_counter() - self.t0
        rate = done / dt if dt > 0 else 0.0
        eta = f"{self.remaining / rate:6.0f} s" if rate > 0 and self.remaining else "     -  "
        skip = f" (+{self.skipped} on disk)" if self.skipped else ""
        return (f"[{'#' * n}{'.' * (self.width - n)}] {done}/{self.total}{skip}: "
                f"{self.completed} completed ({self.passed} pass), {self.failed} failed, "
                f"{self.remaining} remaining | {rate:.2f} {self.unit}/s, eta {eta}")

    def draw(self, final: bool) -> None:
        """Write the count line: in place on a terminal, as its own line elsewhere."""
        if self.quiet:
            return
        end = "\n" if (final or not self.tty) else ""
        with self._lock:
            self.stream.write(("\r" if self.tty else "") + self.line() + end)
            self.stream.flush()

    def close(self) -> None:
        """End the count line (a terminal's in-place line gets its newline)."""
        if self.tty:
            self.draw(final=True)
