"""The local backend's pieces of work: side by side in spawned processes, in the order given."""

from __future__ import annotations

import os

import pytest

from evaluation.scheduling import Work
from wildfire_spoa.backends.local import LocalBackend


def test_parallel_works_run_in_other_processes_and_come_back_in_order():
    works = [Work(f"pid {i}", os.getpid, ()) for i in range(3)] + [Work("sum", sum, ([1, 2, 3],))]
    out = list(LocalBackend(parallel=2).map(works))
    assert [w.name for w, _ in out] == ["pid 0", "pid 1", "pid 2", "sum"]
    assert all(pid != os.getpid() for _, pid in out[:3])
    assert out[3][1] == 6


def test_one_piece_or_parallel_one_runs_here():
    assert next(iter(LocalBackend(parallel=2).map([Work("pid", os.getpid, ())])))[1] == os.getpid()
    assert [r for _, r in LocalBackend(parallel=1).map([Work("a", os.getpid, ())] * 2)] == [os.getpid()] * 2


def test_an_error_of_a_piece_is_raised_as_it_is():
    with pytest.raises(ValueError, match="invalid literal"):
        list(LocalBackend(parallel=2).map([Work("ok", abs, (-1,)), Work("bad", int, ("x",))]))
