"""Atomic writes: the final name holds a whole file or none, even with two writers at once."""

import os
from pathlib import Path

import pytest

from wildfire.files import (
    atomic_folder,
    atomic_write,
    atomic_write_text,
    is_part,
    part_path,
    recover_folder,
)


def test_part_names_are_temporary_and_unique():
    target = Path("runs/x/eval.json")
    names = {part_path(target) for _ in range(50)} | {part_path(target, ".zip") for _ in range(50)}
    assert len(names) == 100
    assert all(is_part(n) and n.parent == target.parent for n in names)
    assert sum(n.suffix == ".zip" for n in names) == 50  # the extension a writer insists on is kept
    assert not is_part(target)


def test_two_writers_of_one_target_do_not_share_a_temporary_file(tmp_path):
    """Writer B starts and finishes while writer A is midway through its file. Had they one
    temporary name, B would publish the file A still writes into, and A's rename would fail."""
    target = tmp_path / "eval.json"

    def writer_a(tmp: Path) -> None:
        with open(tmp, "w") as fh:
            fh.write("A, first half; ")
            fh.flush()
            atomic_write_text(target, "B, whole")
            assert target.read_text() == "B, whole"
            fh.write("A, second half")

    atomic_write(target, writer_a)
    assert target.read_text() == "A, first half; A, second half"
    assert [f.name for f in tmp_path.iterdir()] == ["eval.json"]


def test_a_failed_write_leaves_neither_target_nor_temporary_file(tmp_path):
    target = tmp_path / "eval.json"

    def half_then_fail(tmp: Path) -> None:
        tmp.write_text("half")
        raise KeyboardInterrupt

    with pytest.raises(KeyboardInterrupt):
        atomic_write(target, half_then_fail)
    assert list(tmp_path.iterdir()) == []


def _tree(folder: Path) -> dict[str, str]:
    return {f.relative_to(folder).as_posix(): f.read_text() for f in sorted(folder.rglob("*")) if f.is_file()}


def test_a_folder_rewrite_lands_whole_or_not_at_all(tmp_path):
    folder = tmp_path / "results"
    with atomic_folder(folder) as stage:  # a first write creates the folder
        (stage / "sc").mkdir()
        (stage / "sc" / "a.csv").write_text("a1")
        (stage / "b.csv").write_text("b1")
    before = _tree(folder)
    assert before == {"sc/a.csv": "a1", "b.csv": "b1"}
    with pytest.raises(KeyboardInterrupt), atomic_folder(folder) as stage:
        assert _tree(stage) == before  # the rewrite starts from what the folder holds
        (stage / "sc" / "a.csv").unlink()
        (stage / "b.csv").write_text("b2")
        raise KeyboardInterrupt  # killed midway
    assert _tree(folder) == before and [f.name for f in tmp_path.iterdir()] == ["results"]
    with atomic_folder(folder) as stage:
        (stage / "b.csv").write_text("b2")
    assert _tree(folder) == {"sc/a.csv": "a1", "b.csv": "b2"}
    assert [f.name for f in tmp_path.iterdir()] == ["results"]


def test_what_a_killed_folder_rewrite_left_is_put_right(tmp_path, monkeypatch):
    """Killed between the swap's two renames: the folder is aside as ``.old``, and the next rewrite
    starts from it. A dead writer's copy is removed; a live one's is left to it."""
    folder = tmp_path / "results"
    with atomic_folder(folder) as stage:
        (stage / "b.csv").write_text("b1")
    real_replace, calls = os.replace, []

    def killed_after_first_rename(src, dst):
        calls.append(dst)
        real_replace(src, dst)
        if len(calls) == 1:
            raise KeyboardInterrupt

    monkeypatch.setattr(os, "replace", killed_after_first_rename)
    with pytest.raises(KeyboardInterrupt), atomic_folder(folder) as stage:
        (stage / "b.csv").write_text("b2")
    monkeypatch.setattr(os, "replace", real_replace)
    assert not folder.exists() and [Path(c).suffix for c in calls] == [".old"]
    dead = tmp_path / "results.999999999-0123abcd.part"  # no such pid
    live = part_path(folder)
    for f in (dead, live):
        f.mkdir()
    with atomic_folder(folder) as stage:
        assert _tree(stage) == {"b.csv": "b1"}  # the old folder, put back
    assert _tree(folder) == {"b.csv": "b1"}
    assert sorted(f.name for f in tmp_path.iterdir()) == sorted(["results", live.name])


def test_a_reader_puts_back_a_dead_writers_folder_and_leaves_a_live_swap_alone(tmp_path):
    """``recover_folder`` before a read: a folder a killed writer left aside as ``.old`` is back
    under its name, while a live writer's ``.old`` (its swap under way) is not touched."""
    folder = tmp_path / "results"
    live_old = tmp_path / f"results.{os.getppid()}-0123abcd.old"  # the parent process: alive
    live_old.mkdir()
    (live_old / "b.csv").write_text("b1")
    assert recover_folder(folder) == folder and not folder.exists() and live_old.is_dir()
    dead_old = tmp_path / "results.999999999-0123abcd.old"  # no such pid
    live_old.rename(dead_old)
    recover_folder(folder)
    assert _tree(folder) == {"b.csv": "b1"} and [f.name for f in tmp_path.iterdir()] == ["results"]
    assert recover_folder(tmp_path / "absent" / "results").name == "results"  # no parent: nothing to do


def test_an_empty_folder_made_after_a_killed_swap_does_not_cost_the_old_one(tmp_path):
    """A kill between the swap's renames, then an empty folder under the name (a mkdir, a check
    that it can be written): the reader puts the old folder back in its place. A folder with files
    is the swap's new one, and the old one is removed."""
    folder = tmp_path / "results"
    dead_old = tmp_path / "results.999999999-0123abcd.old"  # no such pid
    dead_old.mkdir()
    (dead_old / "b.csv").write_text("b1")
    folder.mkdir()
    recover_folder(folder)
    assert _tree(folder) == {"b.csv": "b1"} and [f.name for f in tmp_path.iterdir()] == ["results"]
    dead_old.mkdir()
    (dead_old / "b.csv").write_text("b0")
    recover_folder(folder)
    assert _tree(folder) == {"b.csv": "b1"} and [f.name for f in tmp_path.iterdir()] == ["results"]


def test_recovering_beside_a_folder_that_cannot_be_listed_leaves_the_error_to_the_writer(
    tmp_path, monkeypatch
):
    def refused(self):
        raise PermissionError(13, "Permission denied", str(self))

    monkeypatch.setattr(Path, "iterdir", refused)
    assert recover_folder(tmp_path / "results") == tmp_path / "results"
