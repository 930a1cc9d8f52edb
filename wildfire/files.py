"""Atomic file writes, used by every module that writes results: a temporary ``.part`` file beside
the target, then one rename, so a killed process never leaves a half-written file under the
final name. And the readers of input files (NumPy archives, which are never unpickled, JSON and
YAML), whose errors name the file."""

from __future__ import annotations

import errno
import hashlib
import json
import os
import re
import secrets
import shutil
import tempfile
import zipfile
from collections.abc import Callable, Iterator
from contextlib import contextmanager
from pathlib import Path
from typing import Any

import numpy as np

PART_TOKEN = r"(\d+)-[0-9a-f]{8}"  # part_path's token: the writer's pid, then 8 random hex digits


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


def _pid_alive(pid: int) -> bool:
    try:
        os.kill(pid, 0)
    except ProcessLookupError:
        return False
    except PermissionError:  # alive, another user's
        return True
    return True


def recover_folder(path: str | Path) -> Path:
    """Undo what a killed ``atomic_folder`` left beside ``path``, so that a reader sees the folder:
    the old folder put back where a kill fell between the swap's two renames (or removed, once the
    new one is in place; an empty folder made there since is no new one), and the copies of
    processes no longer running removed. A live writer's copies are left to it, so a reader never
    undoes a swap under way."""
    path = Path(path)
    try:
        beside = list(path.parent.iterdir())
    except OSError:  # no such folder, or one this process cannot list: nothing of a writer's to undo
        return path
    pattern = re.compile(rf"{re.escape(path.name)}\.{PART_TOKEN}\.(part|old)")
    left = [(f, m) for f in beside if (m := pattern.fullmatch(f.name)) and f.is_dir()]
    # this process is between no swap's renames while it calls this, so its own .old is left over too
    gone = [(f, m) for f, m in left if int(m[1]) == os.getpid() or not _pid_alive(int(m[1]))]
    olds = sorted((f for f, m in gone if m[2] == "old"), key=lambda f: f.stat().st_mtime)
    if olds and path.is_dir() and not any(path.iterdir()):
        path.rmdir()  # an empty folder made since the kill (a check that it can be written, a mkdir)
    if olds and not path.exists():
        os.replace(olds.pop(), path)
    for f in olds:
        shutil.rmtree(f)
    for f, m in gone:
        if m[2] == "part" and int(m[1]) != os.getpid():
            shutil.rmtree(f)
    return path


@contextmanager
def atomic_folder(path: str | Path) -> Iterator[Path]:
    """Rewrite a folder as one change: the caller writes into a copy beside it (yielded), which then
    replaces it. A process killed before the swap leaves the folder as it was, never part old and
    part new; one killed between the swap's two renames leaves the old folder aside, and the next
    call puts it back."""
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    recover_folder(path)
    stage = part_path(path)
    if path.exists():
        shutil.copytree(path, stage, symlinks=True)
    else:
        stage.mkdir()
    try:
        yield stage
        old = stage.with_suffix(".old")
        if path.exists():
            os.replace(path, old)
        os.replace(stage, path)
        if old.exists():
            shutil.rmtree(old)
    finally:
        if stage.exists():
            shutil.rmtree(stage)


def check_writable(folder: str | Path, flag: str, create: bool = True) -> None:
    """Fail before any work, naming ``flag``, when ``folder`` cannot be created and written. With
    ``create=False`` a missing folder is left uncreated (its nearest existing parent is probed), for
    a command that makes it only once every other check has passed."""
    folder = Path(folder)
    try:
        if create:
            folder.mkdir(parents=True, exist_ok=True)
        probe = folder if create else _nearest_existing(folder)
        if not probe.is_dir():
            raise NotADirectoryError(errno.ENOTDIR, f"{probe} is a file")
        # a probe of this process's own: runs that start side by side check the same folder
        with tempfile.NamedTemporaryFile(dir=probe, prefix=".write-probe-"):
            pass
    except OSError as e:
        raise ValueError(
            f"{flag} = {str(folder)!r} is invalid: the folder is not writable ({e.strerror or e})"
        ) from None


def _nearest_existing(folder: Path) -> Path:
    """``folder`` if it exists, else its nearest parent that does."""
    for p in (folder, *folder.absolute().parents):
        if p.exists():
            return p
    return Path("/")


def first_missing(folder: str | Path) -> Path | None:
    """The outermost folder on ``folder``'s path that does not exist yet (None when ``folder``
    exists): what a command that makes ``folder`` and is then refused must remove again."""
    folder = Path(folder).absolute()
    missing = [p for p in (folder, *folder.parents) if not p.exists()]
    return missing[-1] if missing else None


def _need_file(path: Path) -> None:
    """Raise ``FileNotFoundError`` naming ``path`` unless it is a file."""
    if not path.is_file():
        raise FileNotFoundError(f"{path}: no such file" + (" (it is a folder)" if path.is_dir() else ""))


def read_json(path: str | Path) -> Any:
    """The JSON value in ``path``. A missing file, a folder, or text that is not JSON is an error
    naming the file (the parser's own message names none)."""
    path = Path(path)
    _need_file(path)
    try:
        return json.loads(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise ValueError(f"{path} is not valid JSON: not UTF-8 text") from None
    except json.JSONDecodeError as e:
        raise ValueError(f"{path} is not valid JSON: {e.msg} (line {e.lineno}, column {e.colno})") from None


def read_yaml(path: str | Path) -> Any:
    """The YAML value in ``path`` (None for an empty file), read safely. A missing file, a folder,
    or text that is not YAML is a one-line error naming the file and the place."""
    import yaml

    path = Path(path)
    _need_file(path)
    try:
        return yaml.safe_load(path.read_text(encoding="utf-8"))
    except UnicodeDecodeError:
        raise ValueError(f"{path} is not valid YAML: not UTF-8 text") from None
    except yaml.YAMLError as e:
        mark = getattr(e, "problem_mark", None)
        where = f" (line {mark.line + 1}, column {mark.column + 1})" if mark is not None else ""
        raise ValueError(f"{path} is not valid YAML: {getattr(e, 'problem', None) or e}{where}") from None


def atomic_save_npz(path: str | Path, **arrays: np.ndarray) -> None:
    """``np.savez_compressed`` written atomically."""
    atomic_write(path, lambda tmp: np.savez_compressed(tmp, **arrays), suffix=".npz")


def read_npz(path: str | Path, required: tuple[str, ...] = ()) -> dict[str, np.ndarray]:
    """Every array of a NumPy ``.npz`` archive, read with ``allow_pickle=False`` (an object array,
    whose loading would unpickle, is refused). A missing file, one that is not such an archive, or
    one without a ``required`` array is an error naming the file."""
    path = Path(path)
    _need_file(path)
    try:
        z = np.load(path, allow_pickle=False)
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as e:
        raise ValueError(f"{path}: not a NumPy .npz archive of plain arrays ({type(e).__name__})") from None
    if not isinstance(z, np.lib.npyio.NpzFile):
        raise ValueError(f"{path}: a single NumPy array, not a .npz archive")
    try:
        with z:
            arrays = {k: z[k] for k in z.files}
    except (ValueError, OSError, EOFError, zipfile.BadZipFile) as e:
        raise ValueError(
            f"{path}: an array in it cannot be read without unpickling ({type(e).__name__})"
        ) from None
    missing = [k for k in required if k not in arrays]
    if missing:
        raise ValueError(f"{path}: no array {', '.join(missing)} (it has {', '.join(arrays) or 'none'})")
    return arrays


def file_sha256(path: str | Path) -> str:
    """SHA-256 of a file's bytes, read in blocks of 1 MiB."""
    h = hashlib.sha256()
    with open(path, "rb") as fh:
        for block in iter(lambda: fh.read(1 << 20), b""):
            h.update(block)
    return h.hexdigest()
