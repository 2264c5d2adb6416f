"""Progress of long runs on stderr: a redrawn bar on a terminal, a line every tenth of the way in a
log (CI, pipes), nothing when HANDEYE_PROGRESS=0. Standard library only, so the command line and
the benchmark scripts share it without another dependency.
"""

from __future__ import annotations

import os
import sys
import time
from typing import IO, Iterable, Iterator, Optional, TypeVar

T = TypeVar("T")
BAR_WIDTH = 28
REDRAW_SECONDS = 0.1


def _duration(seconds: float) -> str:
    seconds = max(0.0, seconds)
    if seconds < 60:
        return f"{seconds:.0f}s"
    minutes, secs = divmod(int(round(seconds)), 60)
    return f"{minutes}m{secs:02d}s" if minutes < 60 else f"{minutes // 60}h{minutes % 60:02d}m"


class Progress:
    """Counts steps of a run of `total` (None if unknown) and shows how far it is.

    Use as a context manager (`with Progress(n, "detecting") as bar: ... bar.update()`), or
    through `progress(iterable)`.
    """

    def __init__(self, total: Optional[int], label: str = "", stream: Optional[IO[str]] = None,
                 enabled: Optional[bool] = None):
        self.total = total if total is None else max(0, int(total))
        self.label = label
        self.stream = stream if stream is not None else sys.stderr
        setting = os.environ.get("HANDEYE_PROGRESS", "")
        self.enabled = (setting != "0") if enabled is None else enabled
        self.terminal = bool(getattr(self.stream, "isatty", lambda: False)())
        self.done = 0
        self.start = time.perf_counter()
        self._last_draw = 0.0
        self._last_tenth = 0
        self._closed = False

    def __enter__(self) -> "Progress":
        return self

    def __exit__(self, *exc: object) -> None:
        self.close()

    def _text(self) -> str:
        elapsed = time.perf_counter() - self.start
        head = f"{self.label}: " if self.label else ""
        if not self.total:
            return f"{head}{self.done} done, {_duration(elapsed)}"
        frac = min(1.0, self.done / self.total)
        eta = elapsed / frac - elapsed if frac > 0 else 0.0
        tail = f"{_duration(elapsed)}" + (f", about {_duration(eta)} left" if 0 < frac < 1 else "")
        if self.terminal:
            filled = int(round(BAR_WIDTH * frac))
            bar = "#" * filled + "." * (BAR_WIDTH - filled)
            return f"{head}[{bar}] {self.done}/{self.total} ({tail})"
        return f"{head}{self.done}/{self.total} ({100 * frac:.0f}%, {tail})"

    def update(self, steps: int = 1) -> None:
        self.done += steps
        if not self.enabled or self._closed:
            return
        now = time.perf_counter()
        if self.terminal:
            if now - self._last_draw >= REDRAW_SECONDS or (self.total and self.done >= self.total):
                self._last_draw = now
                self.stream.write("\r\033[K" + self._text())
                self.stream.flush()
        elif self.total:
            tenth = int(10 * min(self.done, self.total) / self.total)
            if tenth > self._last_tenth:
                self._last_tenth = tenth
                print(self._text(), file=self.stream, flush=True)

    def close(self) -> None:
        if self._closed:
            return
        self._closed = True
        if not self.enabled:
            return
        if self.terminal:
            self.stream.write("\r\033[K" + self._text() + "\n")
            self.stream.flush()
        elif not self.total or self._last_tenth < 10:
            print(self._text(), file=self.stream, flush=True)


def progress(items: Iterable[T], total: Optional[int] = None, label: str = "",
             stream: Optional[IO[str]] = None, enabled: Optional[bool] = None) -> Iterator[T]:
    """Yields items, showing progress on stderr; `total` defaults to len(items) where it has one."""
    if total is None:
        try:
            total = len(items)  # type: ignore[arg-type]
        except TypeError:
            total = None
    with Progress(total, label, stream, enabled) as bar:
        for item in items:
            yield item
            bar.update()
