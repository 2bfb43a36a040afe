"""Garbage collection between ticks (reactive_stepping/realtime.py)."""

from __future__ import annotations

import gc
import weakref

from reactive_stepping.realtime import TickCollector


class _Node:
    def __init__(self) -> None:
        self.other: _Node | None = None


def _cycle() -> weakref.ref[_Node]:
    """A reference cycle nobody holds: only the cyclic collector frees it."""
    a, b = _Node(), _Node()
    a.other, b.other = b, a
    return weakref.ref(a)


def test_collection_waits_for_the_tick_end_and_frees_cycles() -> None:
    was_enabled = gc.isenabled()
    collector = TickCollector()
    collector.start()
    try:
        assert not gc.isenabled()
        threshold = gc.get_threshold()[0]
        dead = _cycle()
        keep = [_Node() for _ in range(3 * threshold)]  # well past the threshold
        assert dead() is not None  # no collection inside the "tick"
        assert collector.after_tick() >= 0  # due: collected after it
        assert dead() is None
        assert sum(collector.collections) == 1
        assert collector.after_tick() == -1  # nothing allocated since: nothing due
        del keep
    finally:
        collector.stop()
    assert gc.isenabled() == was_enabled


def test_older_generations_are_collected_at_cpython_thresholds() -> None:
    collector = TickCollector()
    collector.start()
    try:
        t0, t1, _ = gc.get_threshold()
        keep = []
        for _ in range(t1 + 1):
            keep.extend(_Node() for _ in range(t0 + 1))
            collector.after_tick()
        assert collector.collections[0] >= t1 and collector.collections[1] >= 1
    finally:
        collector.stop()


def test_two_collectors_enable_the_collection_when_the_last_stops() -> None:
    a, b = TickCollector(), TickCollector()
    a.start()
    b.start()
    a.stop()
    assert not gc.isenabled()
    b.stop()
    assert gc.isenabled()


def test_disabled_collector_changes_nothing() -> None:
    collector = TickCollector(enabled=False)
    collector.start()
    assert gc.isenabled()
    assert collector.after_tick() == -1
    collector.stop()
    assert gc.isenabled()
