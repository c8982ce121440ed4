"""The namespace's claim: a second graph is refused naming the first; the file goes with a run that ends, and
a graph that opened it just before its removal does not hold a lock on a file no one else can see."""
import fcntl
import os

import pytest

from multiamc_bringup import claim as claim_module
from multiamc_bringup.claim import GraphClaim, GraphInUse, claim_path

NAMESPACE = f"/claim_test_{os.getpid()}"


def test_a_second_claim_is_refused_naming_the_first_and_the_file_goes_with_the_release(tmp_path):
    first = GraphClaim(7, NAMESPACE, tmp_path / "run")
    try:
        with pytest.raises(GraphInUse, match=rf"in use by another graph \(pid {os.getpid()}, writing "
                                             rf"{tmp_path / 'run'}, since "):
            GraphClaim(7, NAMESPACE, tmp_path / "other")
    finally:
        first.release()
    assert not claim_path(7, NAMESPACE).exists()
    first.release()  # idempotent
    again = GraphClaim(7, NAMESPACE, tmp_path / "again")
    again.release()


def test_a_relative_out_is_named_absolute(tmp_path, monkeypatch):
    monkeypatch.chdir(tmp_path)
    first = GraphClaim(7, NAMESPACE, "runs/x")
    try:
        with pytest.raises(GraphInUse, match=rf"writing {tmp_path / 'runs' / 'x'}, since"):
            GraphClaim(7, NAMESPACE, "runs/y")
    finally:
        first.release()


def test_a_file_removed_between_open_and_lock_is_opened_anew(tmp_path, monkeypatch):
    path = claim_path(7, NAMESPACE)
    real, calls = fcntl.flock, []

    def flock(fd, operation):  # the holder ends and removes the file just after this graph opened it
        calls.append(fd)
        if len(calls) == 1:
            os.unlink(path)
        return real(fd, operation)

    path.touch()
    monkeypatch.setattr(claim_module.fcntl, "flock", flock)
    held = GraphClaim(7, NAMESPACE, tmp_path / "run")
    monkeypatch.undo()
    try:
        assert len(calls) == 2 and path.exists()  # the second try locked the file the path names now
        with pytest.raises(GraphInUse):  # so a third graph sees the claim
            GraphClaim(7, NAMESPACE, tmp_path / "third")
    finally:
        held.release()
    assert not path.exists()
