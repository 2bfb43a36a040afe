"""Locating the package's data files (config, scenarios) in a source tree or an install."""

from __future__ import annotations

import os
from pathlib import Path

PACKAGE = "reactive_stepping"
_SOURCE_ROOT = Path(__file__).resolve().parent.parent


def share_dir() -> Path:
    """``share/reactive_stepping`` of an install, or the source tree when run from it."""
    if (_SOURCE_ROOT / "config").is_dir() and (_SOURCE_ROOT / "package.xml").is_file():
        return _SOURCE_ROOT
    if os.environ.get("AMENT_PREFIX_PATH"):
        try:
            from ament_index_python.packages import get_package_share_directory

            return Path(get_package_share_directory(PACKAGE))
        except Exception:  # any failure of the index: fall through to the error below
            pass
    raise FileNotFoundError(
        f"cannot find the share directory of {PACKAGE}: "
        "set AMENT_PREFIX_PATH or run from the source tree"
    )


def config_path(name: str) -> Path:
    """Path of ``config/<name>`` (e.g. ``planner.yaml``)."""
    return share_dir() / "config" / name


def scenario_path(name_or_file: str) -> Path:
    """A scenario given by name (``config/scenarios/<name>.yaml``) or by file path."""
    p = Path(name_or_file)
    if p.suffix in (".yaml", ".yml") and p.is_file():
        return p
    candidate = share_dir() / "config" / "scenarios" / f"{name_or_file}.yaml"
    if not candidate.is_file():
        raise FileNotFoundError(f"unknown scenario {name_or_file!r} (looked for {candidate})")
    return candidate
