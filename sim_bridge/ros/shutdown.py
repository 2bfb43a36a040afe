"""Signals a terminal user can rely on, and children that die with their parent (no rclpy).

* :class:`ShutdownSignals`: the first SIGINT or SIGTERM sets :attr:`requested`
  (the runner then stops the clock and the children, finalizes the MCAP and
  writes summary.json); every further one while shutting down is ignored with
  one line saying so. Nothing is raised asynchronously, so no wait, lock or
  ``finally`` block is ever cut in the middle (a KeyboardInterrupt there can
  leave a lock held or a C++ thread joinable: an abort).
* :func:`child_preexec`: the ``preexec_fn`` of every process the runner starts:
  Linux ``prctl(PR_SET_PDEATHSIG, SIGKILL)``, so the child dies when the runner
  does, SIGKILL of the runner included; SIGINT ignored until the child installs
  its own handler (a node installs one first thing in ``main``), so a signal
  during its imports leaves no traceback. The children run in a session of their
  own (``start_new_session``): a terminal's Ctrl-C reaches the runner only, which
  stops them in order.
"""

from __future__ import annotations

import ctypes
import os
import signal
import sys
import threading
from collections.abc import Callable
from types import FrameType
from typing import Any, TextIO

PR_SET_PDEATHSIG = 1  # linux/prctl.h
PARENT_DEATH_SIGNAL = signal.SIGKILL  # the child cannot outlive a SIGKILLed runner
EXIT_INTERRUPTED = 130  # 128 + SIGINT: interrupted before anything was recorded
HANDLED = (signal.SIGINT, signal.SIGTERM)


class ShutdownSignals:
    """First SIGINT/SIGTERM: :attr:`requested` is set; later ones: one line each, ignored.

    Args:
        what: What the first signal starts, for the line printed then.
        stream: Where the lines go (stderr).
    """

    def __init__(self, what: str = "stopping", stream: TextIO | None = None) -> None:
        self.requested = threading.Event()
        self.signal_name = ""
        self._what = what
        self._stream = stream
        self._previous: dict[int, Any] = {}

    def install(self) -> ShutdownSignals:
        """Take over SIGINT and SIGTERM (main thread only; elsewhere: nothing installed)."""
        if threading.current_thread() is not threading.main_thread():
            return self
        for sig in HANDLED:
            self._previous[sig] = signal.signal(sig, self._on_signal)
        return self

    def restore(self) -> None:
        """The handlers that were there before :meth:`install`."""
        for sig, handler in self._previous.items():
            signal.signal(sig, handler)
        self._previous.clear()

    def _say(self, text: str) -> None:
        stream = self._stream if self._stream is not None else sys.stderr
        try:
            stream.write(text + "\n")
            stream.flush()
        except (OSError, ValueError):
            pass  # a closed terminal must not turn a signal into an exception

    def _on_signal(self, signum: int, frame: FrameType | None) -> None:
        name = signal.Signals(signum).name
        if self.requested.is_set():
            self._say(f"{name} ignored: already shutting down")
            return
        self.signal_name = name
        self.requested.set()
        self._say(f"{name}: {self._what}")


def _set_parent_death_signal() -> None:
    libc = ctypes.CDLL(None, use_errno=True)
    if libc.prctl(PR_SET_PDEATHSIG, int(PARENT_DEATH_SIGNAL), 0, 0, 0) != 0:
        os._exit(127)  # cannot promise to die with the parent: do not start


def make_child_preexec(parent_pid: int) -> Callable[[], None]:
    """The ``preexec_fn`` of a child of ``parent_pid`` (see the module docstring)."""

    def preexec() -> None:
        if sys.platform.startswith("linux"):  # elsewhere: the runner's finally stops them
            _set_parent_death_signal()
        if os.getppid() != parent_pid:  # the parent died before prctl: nobody to signal us
            os._exit(127)
        signal.signal(signal.SIGINT, signal.SIG_IGN)

    return preexec


def child_preexec() -> Callable[[], None]:
    """``make_child_preexec`` of this process."""
    return make_child_preexec(os.getpid())
