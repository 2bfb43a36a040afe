"""Python's garbage collector out of the control tick.

CPython runs its cyclic garbage collector whenever allocations outnumber deallocations
by a threshold (700 objects for the youngest generation), i.e. at an arbitrary line of
whatever code is running: in a controller, in the middle of a tick. Measured on the
bench's push cases (``reactive-stepping bench``, 3200 ticks): 19 collections of the
youngest generation inside ticks, 0.6 ms median, 1.6 ms the longest, and 1.0 ms for
the next one; a full collection in a ROS node with its middleware objects takes longer.

:class:`TickCollector` moves them between ticks:

* at start, everything allocated so far (the model, the caches, rclpy) is collected once
  and frozen (:func:`gc.freeze`: moved to a permanent generation that later collections
  never traverse);
* the automatic collection is disabled while a node uses the collector;
* after each tick's output is out, :meth:`TickCollector.after_tick` runs the collection
  CPython itself would have run by now (same thresholds, same generation), so memory is
  bounded as before and the time is spent in the idle part of the period.
"""

from __future__ import annotations

import gc
import threading

_lock = threading.Lock()
_users = 0  # started collectors of this process (the automatic collection is off while > 0)


class TickCollector:
    """Collects garbage after a tick instead of inside it (module docstring).

    Args:
        enabled: False: a no-op (CPython's automatic collection stays on).
    """

    def __init__(self, enabled: bool = True) -> None:
        self.enabled = enabled
        self.collections = [0, 0, 0]  # [-] per generation, run by after_tick
        self._started = False

    def start(self) -> None:
        """Collect and freeze what exists, then disable the automatic collection."""
        global _users
        if not self.enabled or self._started:
            return
        with _lock:
            gc.collect()
            gc.freeze()
            gc.disable()
            _users += 1
        self._started = True

    def after_tick(self) -> int:
        """The collection CPython's thresholds call for now, if any.

        Returns:
            The generation collected, or -1 (nothing due).
        """
        if not self._started:
            return -1
        thresholds = gc.get_threshold()
        counts = gc.get_count()
        if counts[0] < thresholds[0]:
            return -1
        generation = 0
        for g in (1, 2):  # as CPython: the oldest generation whose count is over its threshold
            if counts[g] >= thresholds[g]:
                generation = g
        gc.collect(generation)
        self.collections[generation] += 1
        return generation

    def stop(self) -> None:
        """Give the collection back to CPython (when no other collector of the process
        runs)."""
        global _users
        if not self._started:
            return
        self._started = False
        with _lock:
            _users -= 1
            if _users == 0:
                gc.enable()
