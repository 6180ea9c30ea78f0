"""A ROS process started by a test: its output read as it comes, and a timed SIGINT."""

from __future__ import annotations

import os
import signal
import subprocess
import threading
import time
from typing import TYPE_CHECKING

if TYPE_CHECKING:
    from collections.abc import Mapping, Sequence
    from pathlib import Path
    from types import TracebackType

#: The line every node logs once it spins (`tirefriction_ros.nodes.common.run_nodes`).
STARTED = ']: started'


class RosProcess:
    """A child process in its own session; stdout and stderr merged and collected.

    Use as a context manager: whatever is still running on exit is killed.
    """

    def __init__(self, argv: Sequence[str], *, env: Mapping[str, str] | None = None,
                 cwd: Path | None = None) -> None:
        self.argv = list(argv)
        self.popen = subprocess.Popen(
            self.argv, stdout=subprocess.PIPE, stderr=subprocess.STDOUT, text=True,
            env=None if env is None else dict(env), cwd=cwd, start_new_session=True,
        )
        self.lines: list[str] = []
        self._reader = threading.Thread(target=self._read, daemon=True)
        self._reader.start()

    def _read(self) -> None:
        assert self.popen.stdout is not None
        for line in self.popen.stdout:
            self.lines.append(line)

    @property
    def output(self) -> str:
        """Everything the process has written so far."""
        return ''.join(self.lines)

    def wait_for(self, text: str, timeout_s: float) -> bool:
        """Wait until a line holds ``text``; False on timeout or if the process ended first."""
        deadline = time.monotonic() + timeout_s
        while time.monotonic() < deadline:
            if any(text in line for line in self.lines):
                return True
            if self.popen.poll() is not None:
                self._reader.join(timeout=5.0)
                return any(text in line for line in self.lines)
            time.sleep(0.02)
        return False

    def interrupt(self, timeout_s: float) -> tuple[int | None, float]:
        """Send SIGINT and wait; return the exit status (None if still running) and the seconds
        it took to exit."""
        start = time.monotonic()
        self.popen.send_signal(signal.SIGINT)
        try:
            status: int | None = self.popen.wait(timeout=timeout_s)
        except subprocess.TimeoutExpired:
            status = None
        elapsed = time.monotonic() - start
        if status is not None:
            self._reader.join(timeout=5.0)
        return status, elapsed

    def kill(self) -> None:
        """Kill the process's whole session, if it still runs."""
        if self.popen.poll() is None:
            os.killpg(self.popen.pid, signal.SIGKILL)
            self.popen.wait()

    def __enter__(self) -> RosProcess:
        return self

    def __exit__(self, kind: type[BaseException] | None, value: BaseException | None,
                 traceback: TracebackType | None) -> None:
        self.kill()
