"""Atomic writes: the final name holds a whole file or none, even with two writers at once."""

from pathlib import Path

import pytest

from wildfire.files import atomic_write, atomic_write_text, is_part, part_path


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
