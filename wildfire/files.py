"""Atomic file writes, used by every module that writes results: a temporary ``.part`` file beside
the target, then one rename, so a killed process never leaves a half-written file under the
final name."""

from __future__ import annotations

import json
import os
import secrets
import tempfile
from collections.abc import Callable
from pathlib import Path
from typing import Any


def part_path(path: Path, suffix: str = "") -> Path:
    """A fresh temporary name for a file written before its rename: unique to this process and call,
    so two writers of one target never publish each other's half-written file (``suffix`` keeps an
    extension that a writer insists on, e.g. ``.zip`` or ``.npz``)."""
    token = f"{os.getpid()}-{secrets.token_hex(4)}"
    return path.with_name(f"{path.stem}.{token}.part{suffix}" if suffix else f"{path.name}.{token}.part")


def is_part(path: Path) -> bool:
    """Whether ``path`` is a temporary file of ``atomic_write`` (one a kill left behind is garbage)."""
    return path.name.endswith(".part") or ".part." in path.name


def atomic_write(path: str | Path, write: Callable[[Path], Any], suffix: str = "") -> Path:
    """``write(tmp)`` then rename ``tmp`` onto ``path``; the temporary file is removed on error."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = part_path(path, suffix)
    try:
        write(tmp)
        os.replace(tmp, path)
    finally:
        if tmp.exists():
            tmp.unlink()
    return path


def atomic_write_bytes(path: str | Path, data: bytes) -> Path:
    """Write ``data`` to ``path`` atomically (flushed to disk before the rename)."""

    def _write(tmp: Path) -> None:
        with open(tmp, "wb") as fh:
            fh.write(data)
            fh.flush()
            os.fsync(fh.fileno())

    return atomic_write(path, _write)


def atomic_write_text(path: str | Path, text: str) -> Path:
    """Write UTF-8 text atomically."""
    return atomic_write_bytes(path, text.encode("utf-8"))


def atomic_write_json(path: str | Path, obj: Any) -> Path:
    """Write strict JSON atomically (indent 2; NaN and infinities are refused, not written)."""
    return atomic_write_text(path, json.dumps(obj, indent=2, default=str, allow_nan=False))


def check_writable(folder: str | Path, flag: str) -> None:
    """Fail before any work, naming ``flag``, when ``folder`` cannot be created and written."""
    folder = Path(folder)
    try:
        folder.mkdir(parents=True, exist_ok=True)
        # a probe of this process's own: runs that start side by side check the same folder
        with tempfile.NamedTemporaryFile(dir=folder, prefix=".write-probe-"):
            pass
    except OSError as e:
        raise ValueError(
            f"{flag} = {str(folder)!r} is invalid: the folder is not writable ({e.strerror or e})"
        ) from None
