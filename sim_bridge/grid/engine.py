"""The grid engine: cases on Ray actors (or serially), streamed to a results store.

:func:`run_cases` runs every case not already finished in the store:

* ``workers >= 1``: on Ray. Without ``address`` a local Ray instance with
  ``workers`` CPUs is started (and stopped at the end); with ``address``
  (``ray start --head`` on one machine, ``ray start --address HEAD:6379`` on
  the others) the running cluster is joined and ``workers`` actors are placed
  on it (default: one per CPU of the cluster). Each actor is one
  :class:`~sim_bridge.grid.worker.CaseRunner`: it imports and compiles once and
  resets its simulation between cases; each case is one actor task.
* ``workers == 0``: serially in this process, on one runner (the reference the
  Ray result must equal case for case).

Results go to the store as they finish, in completion order. A case that
raises is run once more (:data:`MAX_ATTEMPTS`); if it fails again an
``error`` row is written with the exception text. An actor lost with its
worker is replaced and its case retried the same way. ``resume`` keeps the
store and skips the cases already ``ok`` in it; otherwise the store starts
empty. Ctrl-C stops the sweep; what finished is in the store.
"""

from __future__ import annotations

import collections
import contextlib
import logging
import math
import os
import sys
import time
from collections.abc import Callable, Iterator, Sequence
from dataclasses import dataclass
from typing import Any, Protocol

from sim_bridge.grid.cases import Case
from sim_bridge.grid.store import CaseStatus, ResultStore
from sim_bridge.grid.worker import ERROR_KEY

LOG = logging.getLogger(__name__)

MAX_ATTEMPTS = 2  # [-] a failed case is retried once
ENV_VARS = ("MUJOCO_GL", "PYOPENGL_PLATFORM")  # passed to every Ray worker
# not shipped to the workers with the source tree
SHIP_EXCLUDES = (
    ".git",
    ".venv",
    "out",
    "build",
    "install",
    "log",
    "*.egg-info",
    "__pycache__",
    ".mypy_cache",
    ".ruff_cache",
    ".pytest_cache",
    "*.mcap",
    "*.mp4",
    "docs",
)


class Progress(Protocol):
    """What the engine reports to (:class:`ProgressBar`)."""

    def start(self, total: int, skipped: int) -> None: ...
    def update(self, row: dict[str, Any]) -> None: ...
    def close(self) -> None: ...


class ProgressBar:
    """A tqdm bar (rate, ETA) on a terminal; plain lines when stderr is not a TTY."""

    def __init__(self, stream: Any = None, enabled: bool = True) -> None:
        self._stream = stream if stream is not None else sys.stderr
        self._enabled = enabled
        self._tty = bool(getattr(self._stream, "isatty", lambda: False)())
        self._bar: Any = None
        self._total = 0
        self._done = 0
        self._t0 = 0.0

    def start(self, total: int, skipped: int) -> None:
        """``total`` cases to run now (``skipped``: already in the store)."""
        self._total, self._done, self._t0 = total, 0, time.perf_counter()
        if not self._enabled:
            return
        if skipped:
            print(f"resume: {skipped} cases already done, {total} to run", file=self._stream)
        if self._tty:
            from tqdm import tqdm

            self._bar = tqdm(total=total, unit="case", file=self._stream, smoothing=0.1)

    def update(self, row: dict[str, Any]) -> None:
        """One case finished."""
        self._done += 1
        if not self._enabled:
            return
        status = row.get("status")
        outcome = (
            "ERROR"
            if status == CaseStatus.ERROR.value
            else ("fell" if row.get("fell") else "stands")
        )
        if self._bar is not None:
            self._bar.set_postfix_str(outcome, refresh=False)
            self._bar.update(1)
            return
        elapsed = time.perf_counter() - self._t0
        rate = self._done / elapsed if elapsed > 0.0 else 0.0  # [case/s]
        eta = (self._total - self._done) / rate if rate > 0.0 else math.inf  # [s]
        print(
            f"[{self._done}/{self._total}] {outcome:6s} {row.get('key', '')} "
            f"({rate * 60.0:.1f} case/min, ETA {eta / 60.0:.1f} min)",
            file=self._stream,
            flush=True,
        )

    def close(self) -> None:
        """End the bar."""
        if self._bar is not None:
            self._bar.close()


@dataclass
class EngineReport:
    """What a :func:`run_cases` call did."""

    total: int  # [-] cases asked for
    skipped: int  # [-] already ok in the store (resume)
    run: int  # [-] finished now (ok or error)
    errors: int  # [-] error rows written now
    workers: int  # [-] runners (0: serial, counted as 1 below)
    startup_time: float  # [s] wall time until every runner had imported and compiled
    wall_time: float  # [s] first case submitted to last case finished
    sim_time: float  # [s] simulated time of the cases run now

    @property
    def throughput_per_worker(self) -> float:
        """Simulated seconds per wall second per worker."""
        n = max(self.workers, 1)
        return self.sim_time / self.wall_time / n if self.wall_time > 0.0 else 0.0

    def line(self) -> str:
        """One line for the terminal."""
        mode = f"{self.workers} Ray worker(s)" if self.workers else "serial"
        return (
            f"{self.run} cases run ({self.errors} errors, {self.skipped} skipped) on {mode}: "
            f"start-up {self.startup_time:.1f} s, {self.wall_time:.1f} s wall for "
            f"{self.sim_time:.1f} s simulated = "
            f"{self.throughput_per_worker:.2f} sim s / wall s / worker"
        )


def error_row(case: Case, attempts: int, error: str) -> dict[str, Any]:
    """The row of a case that failed every attempt."""
    return {
        "key": case.key,
        "status": CaseStatus.ERROR.value,
        "attempts": attempts,
        "error": error,
        "command": case.command(),
        **dict(case.labels),
    }


def _serial(
    todo: Sequence[Case], emit: Callable[[dict[str, Any]], None], factory: Callable[[], Any]
) -> tuple[float, float]:
    t0 = time.perf_counter()
    runner = factory()
    t1 = time.perf_counter()
    for case in todo:
        error = ""
        for attempt in range(1, MAX_ATTEMPTS + 1):
            row = runner.run_safe(case.to_dict())
            if ERROR_KEY in row:
                error = str(row[ERROR_KEY])
                LOG.warning("case failed (attempt %d): %s: %s", attempt, case.key, error)
                runner = factory()  # a clean runner for the retry, as a new actor would be
                continue
            emit({**row, "status": CaseStatus.OK.value, "attempts": attempt})
            break
        else:
            emit(error_row(case, MAX_ATTEMPTS, error))
    return t1 - t0, time.perf_counter() - t1


def ray_runtime_env() -> dict[str, Any]:
    """What every Ray worker gets: the rendering variables and this source tree.

    The source tree (the folder holding ``reactive_stepping``, ``sim_bridge`` and
    ``config``) is shipped as the job's ``working_dir``, so workers on other
    machines run the driver's code and scenarios (their Python environment still
    needs ``requirements.txt``), and local workers never mix two trees.
    """
    from reactive_stepping.resources import share_dir

    env: dict[str, Any] = {
        "env_vars": {k: os.environ[k] for k in ENV_VARS if k in os.environ},
    }
    try:
        root = share_dir()
    except FileNotFoundError:
        return env
    if (root / "sim_bridge").is_dir() and (root / "reactive_stepping").is_dir():
        env["working_dir"] = str(root)
        env["excludes"] = list(SHIP_EXCLUDES)
    return env


def _ray_init(workers: int | None, address: str | None) -> bool:
    """Start or join Ray; True if this call started a local instance."""
    import ray

    runtime_env = ray_runtime_env()
    if ray.is_initialized():
        return False
    if address:
        ray.init(address=address, runtime_env=runtime_env, logging_level=logging.WARNING)
        return False
    ray.init(
        num_cpus=workers,
        include_dashboard=False,
        runtime_env=runtime_env,
        logging_level=logging.WARNING,
    )
    return True


@contextlib.contextmanager
def ray_session(workers: int | None, address: str | None) -> Iterator[None]:
    """One Ray instance (or cluster connection) for several :func:`run_cases` calls.

    ``workers == 0`` (serial): nothing is started.
    """
    started = False
    if workers != 0:
        started = _ray_init(workers, address)
    try:
        yield
    finally:
        if started:
            import ray

            ray.shutdown()


def _on_ray(
    todo: Sequence[Case],
    emit: Callable[[dict[str, Any]], None],
    workers: int | None,
    address: str | None,
    factory: Callable[[], Any],
) -> tuple[float, float, int]:
    import ray
    from ray.exceptions import RayActorError, RayError, RayTaskError

    t0 = time.perf_counter()
    started = _ray_init(workers, address)
    try:
        n = workers if workers else max(int(ray.cluster_resources().get("CPU", 1)), 1)
        actor_cls: Any = ray.remote(num_cpus=1)(factory)
        actors: list[Any] = [actor_cls.remote() for _ in range(n)]
        ray.get([a.ping.remote() for a in actors])  # every actor has imported and compiled
        t1 = time.perf_counter()
        queue = collections.deque((case, 1) for case in todo)
        inflight: dict[Any, tuple[Case, int, int]] = {}

        def submit(slot: int) -> None:
            case, attempt = queue.popleft()
            inflight[actors[slot].run_safe.remote(case.to_dict())] = (case, attempt, slot)

        for slot in range(n):
            if queue:
                submit(slot)
        while inflight:
            done, _ = ray.wait(list(inflight), num_returns=1)
            case, attempt, slot = inflight.pop(done[0])
            error = ""
            try:
                row = ray.get(done[0])
            except RayActorError as exc:  # the worker (or its node) is gone: a new actor
                error = f"worker lost: {exc}"
                actors[slot] = actor_cls.remote()
            except (RayTaskError, RayError) as exc:  # e.g. an unpicklable result
                error = f"{type(exc).__name__}: {exc}"
            else:
                if ERROR_KEY in row:
                    error = str(row[ERROR_KEY])
            if error:
                LOG.warning("case failed (attempt %d): %s: %s", attempt, case.key, error)
                if attempt < MAX_ATTEMPTS:
                    queue.appendleft((case, attempt + 1))
                else:
                    emit(error_row(case, attempt, error))
            else:
                emit({**row, "status": CaseStatus.OK.value, "attempts": attempt})
            if queue:
                submit(slot)
        return t1 - t0, time.perf_counter() - t1, n
    finally:
        if started:
            ray.shutdown()


def run_cases(
    cases: Sequence[Case],
    store: ResultStore,
    *,
    workers: int | None = None,
    address: str | None = None,
    resume: bool = False,
    progress: Progress | None = None,
    runner_factory: Callable[[], Any] | None = None,
) -> EngineReport:
    """Run the cases not yet ``ok`` in ``store`` (see the module docstring)."""
    from sim_bridge.grid.worker import CaseRunner

    factory = runner_factory if runner_factory is not None else CaseRunner
    keys = [c.key for c in cases]
    if len(set(keys)) != len(keys):
        raise ValueError("run_cases: two cases with the same key")
    done = store.finished() if resume else set()
    todo = [c for c in cases if c.key not in done]
    store.start(fresh=not resume)
    bar: Progress = progress if progress is not None else ProgressBar(enabled=False)
    bar.start(len(todo), len(cases) - len(todo))
    counts = {"run": 0, "errors": 0}
    sim_time = [0.0]

    def emit(row: dict[str, Any]) -> None:
        store.append(row)
        counts["run"] += 1
        if row["status"] == CaseStatus.ERROR.value:
            counts["errors"] += 1
        else:
            sim_time[0] += float(row.get("sim_time", 0.0))
        bar.update(row)

    try:
        if not todo:
            startup, wall, n = 0.0, 0.0, workers or 0
        elif workers == 0:
            startup, wall = _serial(todo, emit, factory)
            n = 0
        else:
            startup, wall, n = _on_ray(todo, emit, workers, address, factory)
    finally:
        store.close()
        bar.close()
    return EngineReport(
        total=len(cases),
        skipped=len(cases) - len(todo),
        run=counts["run"],
        errors=counts["errors"],
        workers=n,
        startup_time=startup,
        wall_time=wall,
        sim_time=sim_time[0],
    )
