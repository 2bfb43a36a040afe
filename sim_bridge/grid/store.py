"""The results stream: one JSON line per finished case, the checkpoint of a sweep.

``results.jsonl``: each line is one object with at least ``key`` (the case's
``run`` command), ``status`` (:class:`CaseStatus`: ``ok`` or ``error``) and
``attempts``; ``ok`` lines carry the result row, ``error`` lines ``error``
(the exception text of the last attempt). Lines are appended and flushed to
disk (``fsync``) as cases finish, so a sweep killed at any moment loses at
most the cases still running; a half-written last line (killed mid-write) is
ignored when the file is read back. The last line of a key wins.
"""

from __future__ import annotations

import enum
import json
import os
from collections.abc import Iterable
from pathlib import Path
from typing import Any, TextIO


class CaseStatus(enum.Enum):
    """How a case ended."""

    OK = "ok"
    ERROR = "error"


class ResultStore:
    """Append-only JSONL of case results (see the module docstring)."""

    def __init__(self, path: Path) -> None:
        self.path = path
        self._file: TextIO | None = None

    def read(self) -> dict[str, dict[str, Any]]:
        """key -> last complete row of the file (empty if there is no file)."""
        rows: dict[str, dict[str, Any]] = {}
        if not self.path.exists():
            return rows
        with self.path.open() as f:
            for line in f:
                line = line.strip()
                if not line:
                    continue
                try:
                    row = json.loads(line)
                except json.JSONDecodeError:  # killed mid-write: the case runs again
                    continue
                if isinstance(row, dict) and "key" in row:
                    rows[str(row["key"])] = row
        return rows

    def finished(self) -> set[str]:
        """Keys of the cases that finished OK (``--resume`` skips them)."""
        return {k for k, r in self.read().items() if r.get("status") == CaseStatus.OK.value}

    def start(self, fresh: bool) -> None:
        """Open for appending (``fresh``: truncate first)."""
        self.path.parent.mkdir(parents=True, exist_ok=True)
        if not fresh and self.path.exists():
            self._terminate_last_line()
        self._file = self.path.open("w" if fresh else "a")

    def _terminate_last_line(self) -> None:
        """A half-written last line gets its newline, so the next row starts a line."""
        with self.path.open("rb+") as f:
            f.seek(0, os.SEEK_END)
            if f.tell() == 0:
                return
            f.seek(-1, os.SEEK_END)
            if f.read(1) != b"\n":
                f.write(b"\n")

    def append(self, row: dict[str, Any]) -> None:
        """Write one row and flush it to disk."""
        if self._file is None:
            raise RuntimeError("ResultStore.append before start()")
        self._file.write(json.dumps(row, sort_keys=True) + "\n")
        self._file.flush()
        os.fsync(self._file.fileno())

    def close(self) -> None:
        """Close the file."""
        if self._file is not None:
            self._file.close()
            self._file = None


def rows_in_order(keys: Iterable[str], rows: dict[str, dict[str, Any]]) -> list[dict[str, Any]]:
    """The rows of ``keys`` in that order (missing keys are left out)."""
    return [rows[k] for k in keys if k in rows]
