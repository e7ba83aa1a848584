"""A background loop: a daemon thread that calls ``step()`` every ``poll_s`` until stopped."""

from __future__ import annotations

import logging
import threading

log = logging.getLogger(__name__)


class BackgroundLoop:
    """Calls :meth:`step` in a daemon thread every ``poll_s``, or sooner after :meth:`wake`.

    An exception in a step is logged and the loop goes on: the next pass starts from
    the database again.
    """

    def __init__(self, name: str, poll_s: float):
        self.name = name
        self.poll_s = poll_s
        self._stop = threading.Event()
        self._wake = threading.Event()
        self._thread: threading.Thread | None = None

    def step(self) -> None:
        """One pass of the loop (public so that tests can drive it)."""
        raise NotImplementedError

    def start(self) -> None:
        """Run the loop in a daemon thread."""
        self._thread = threading.Thread(target=self._loop, name=self.name, daemon=True)
        self._thread.start()

    def wake(self) -> None:
        """Run the next pass now instead of after ``poll_s``."""
        self._wake.set()

    def stop(self, timeout_s: float = 10.0) -> None:
        """Stop the loop after its current pass."""
        self._stop.set()
        self._wake.set()
        if self._thread is not None:
            self._thread.join(timeout_s)

    def _loop(self) -> None:
        while not self._stop.is_set():
            try:
                self.step()
            except Exception:
                log.exception("%s: step failed; retrying", self.name)
            self._wake.wait(self.poll_s)
            self._wake.clear()
