"""``bikesim run --view``: a view that cannot be served is one line and exit 2, before any trial."""

from __future__ import annotations

import socket
from pathlib import Path

import pytest

from tests.conftest import DEMO, run_cli


@pytest.mark.parametrize("option", ["--view", "--console"])
def test_a_port_in_use_is_refused_before_anything_is_written(tmp_path: Path, option: str) -> None:
    taken = socket.create_server(("127.0.0.1", 0))
    try:
        port = taken.getsockname()[1]
        result = run_cli("run", DEMO, "--out", tmp_path / "runs", "--pace", "1",
                         option, f"127.0.0.1:{port}")
    finally:
        taken.close()
    assert result.returncode == 2, result.stderr
    assert "Traceback" not in result.stderr
    (line,) = result.stderr.strip().splitlines()
    assert f"{option}: '127.0.0.1:{port}': cannot listen there" in line
    assert result.stdout == ""
    assert not (tmp_path / "runs").exists()


def test_a_bad_host_or_a_view_with_no_pace_is_refused(tmp_path: Path) -> None:
    for options, expected in (
        (("--pace", "1", "--view", "no-such-host.invalid:8766"), "cannot resolve the host"),
        (("--view", "8766"), "add --realtime, or --pace 1"),
        (("--pace", "1", "--view", "http://x"), "expected [HOST:]PORT"),
    ):
        result = run_cli("run", DEMO, "--out", tmp_path / "runs", *options)
        assert result.returncode == 2, result.stderr
        (line,) = result.stderr.strip().splitlines()
        assert expected in line and "--view" in line
        assert not (tmp_path / "runs").exists()


def test_a_later_refusal_prints_nothing_of_what_was_set_up_before_it(tmp_path: Path) -> None:
    """The view binds first; the live server's port, the same one, is then in use. The
    refusal is the only line: no view address announced for a session that never starts."""
    with socket.socket() as probe:
        probe.bind(("127.0.0.1", 0))
        port = probe.getsockname()[1]
    result = run_cli("run", DEMO, "--out", tmp_path / "runs", "--pace", "1",
                     "--view", f"127.0.0.1:{port}", "--live", f"127.0.0.1:{port}")
    assert result.returncode == 2, result.stderr
    assert result.stderr.strip().splitlines() == [
        f"bikesim: error: --live: '127.0.0.1:{port}': cannot listen there: Address already in use"]
    assert result.stdout == ""
    assert not (tmp_path / "runs").exists()
