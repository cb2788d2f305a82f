"""A step in a child process: its answer, its errors, its progress, and its death, diagnosed."""

from __future__ import annotations

import os

import pytest

from pitchlab.core.errors import PitchlabError
from pitchlab.execution.isolation import ProcessDied, call_isolated


def _square(x, progress=None):
    if progress is not None:
        progress(f"squaring {x}")
    return x * x, os.getpid()


def _refuse(message):
    raise PitchlabError(message)


def _abort(*args, **kwargs):
    os.abort()  # what JSBSim does on a C++ exception it does not report


def test_the_answer_and_the_progress_come_back_from_another_process():
    said = []
    value, pid = call_isolated(_square, 7, progress=said.append)
    assert value == 49 and pid != os.getpid()
    assert said == ["squaring 7"]


def test_an_exception_in_the_child_is_raised_here():
    with pytest.raises(PitchlabError, match="^no such thing$"):
        call_isolated(_refuse, "no such thing")


def test_an_abort_in_the_child_is_named_and_the_caller_lives():
    with pytest.raises(ProcessDied, match=r"JSBSim aborted the process \(signal 6, SIGABRT"):
        call_isolated(_abort)


def test_an_abort_while_designing_refuses_the_campaign_in_one_line(tmp_path, monkeypatch):
    """The campaign's design step runs isolated: JSBSim aborting there (issue 10, defect 1) refuses
    the campaign with the cause named, and the main process writes nothing."""
    from pitchlab.campaign import runner

    monkeypatch.setattr(runner, "design_specs", _abort)
    out = tmp_path / "c"
    with pytest.raises(PitchlabError) as caught:
        runner.compare(["thesis_12p5deg_bench"], controllers=("pi",), seeds=1, out=out, workers=1)
    message = str(caught.value)
    assert message.startswith("campaign refused, nothing was run: the process designing the controllers died")
    assert "signal 6" in message and "\n" not in message
    assert not out.exists()
