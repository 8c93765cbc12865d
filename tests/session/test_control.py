"""The operator's commands: what each line typed on the terminal does, and a Go kept for
the next wait."""

from __future__ import annotations

import threading
import time

from bikesim.session.control import SessionControl, read_commands


def test_each_terminal_line_is_its_command() -> None:
    control = SessionControl()
    read_commands(["p\n", "n rider asked for water\n", "zzz\n"], control)
    assert control.paused and not control.ended
    assert [note.text for note in control.take_notes()] == ["rider asked for water"]
    read_commands(["r\n", "a\n", "q\n"], control)
    assert not control.paused and control.ended
    assert control.abort_requested() and not control.abort_requested()  # consumed
    assert control.take_go() is None
    before = time.monotonic()
    read_commands(["\n"], control)  # Enter alone is Go
    given = control.take_go()
    assert given is not None and given >= before
    assert control.take_go() is None  # one Go ends one wait


def test_a_go_from_another_thread_wakes_a_waiting_loop() -> None:
    control = SessionControl()
    threading.Timer(0.2, control.go).start()
    started = time.monotonic()
    while control.take_go() is None:
        control.wait(5.0)
        assert time.monotonic() - started < 5.0
    assert time.monotonic() - started > 0.15  # it waited for the Go
