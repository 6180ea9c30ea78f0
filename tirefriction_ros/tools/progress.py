"""A dependency-free progress bar on stderr."""

from __future__ import annotations

import sys
import time
from typing import TYPE_CHECKING, TextIO, TypeVar

if TYPE_CHECKING:
    from collections.abc import Iterable, Iterator

T = TypeVar('T')


class Progress:
    """Count work items and draw ``label [#####.....] 5/10 3.2s item``.

    On a terminal the bar redraws in place; elsewhere (CI logs, pipes) one
    line is written at every quarter, so logs stay short.

    Parameters
    ----------
    label : str
        What is being done.
    total : int
        Number of items.
    stream : file, optional
        Where to draw; default stderr.
    """

    def __init__(self, label: str, total: int, stream: TextIO | None = None) -> None:
        self.label = label
        self.total = max(total, 1)
        self.stream = stream if stream is not None else sys.stderr
        self.done = 0
        self.started = time.monotonic()
        self.tty = bool(getattr(self.stream, 'isatty', lambda: False)())
        self._quarter = -1

    def advance(self, item: str = '') -> None:
        """Mark one item done."""
        self.done += 1
        width = 30
        filled = int(width * self.done / self.total)
        elapsed = time.monotonic() - self.started
        line = (
            f'{self.label} [{"#" * filled}{"." * (width - filled)}] '
            f'{self.done}/{self.total} {elapsed:.1f}s {item}'
        )
        if self.tty:
            end = '\n' if self.done >= self.total else ''
            self.stream.write(f'\r\x1b[K{line}{end}')
            self.stream.flush()
            return
        quarter = 4 * self.done // self.total
        if quarter != self._quarter:
            self._quarter = quarter
            self.stream.write(line + '\n')
            self.stream.flush()


def track(items: Iterable[T], label: str, total: int) -> Iterator[T]:
    """Yield from ``items`` while drawing a progress bar."""
    bar = Progress(label, total)
    for item in items:
        yield item
        bar.advance()
