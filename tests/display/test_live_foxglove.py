"""``bikesim run --live``: Foxglove's WebSocket protocol serves the trial's channels as it runs,
with the schemas of its file."""

from __future__ import annotations

import socket
import struct
import time
from pathlib import Path
from typing import Any

import orjson
from websockets.sync.client import connect

from bikesim.record.mcap import read_trial
from tests.display.live_run import Subscriber, live_run, one_trial_experiment

SUBPROTOCOLS = ["foxglove.websocket.v1", "foxglove.sdk.v1"]
"""What a client offers: the protocol's original name and the one the Foxglove SDK (0.30)
answers to; its server accepts only the second."""
MESSAGE_DATA = 1
"""The binary opcode of a message (Foxglove WebSocket protocol, docs/spec.md)."""


def _free_port() -> int:
    with socket.create_server(("127.0.0.1", 0)) as probe:
        return int(probe.getsockname()[1])


def _connect_while_the_trial_runs(port: int, deadline: float) -> Any:
    while True:
        try:
            return connect(f"ws://127.0.0.1:{port}", subprotocols=SUBPROTOCOLS)
        except OSError:
            if time.monotonic() > deadline:
                raise
            time.sleep(0.05)


def test_a_client_receives_the_advertised_channels_and_their_messages_during_a_trial(
        tmp_path: Path) -> None:
    experiment = one_trial_experiment(tmp_path)
    port = _free_port()
    with live_run(experiment, tmp_path / "runs", "--pace", "1", "--live", f"127.0.0.1:{port}") as run:
        Subscriber(run.url)  # a view, for which the first trial starts
        connection = _connect_while_the_trial_runs(port, time.monotonic() + 30)
        with connection:
            assert connection.subprotocol == "foxglove.sdk.v1"
            channels: dict[int, dict[str, Any]] = {}
            info: dict[str, Any] = {}
            while not any(c["topic"] == "/bike/state" for c in channels.values()):
                message = orjson.loads(connection.recv(timeout=10))
                if message["op"] == "serverInfo":
                    info = message
                elif message["op"] == "advertise":
                    channels.update({c["id"]: c for c in message["channels"]})
            bike = next(c for c in channels.values() if c["topic"] == "/bike/state")
            connection.send(orjson.dumps({"op": "subscribe", "subscriptions": [
                {"id": 1, "channelId": bike["id"]}]}).decode())
            received = []
            while len(received) < 5:
                data = connection.recv(timeout=10)
                if isinstance(data, str):  # more channels, as the trial adds them
                    message = orjson.loads(data)
                    if message["op"] == "advertise":
                        channels.update({c["id"]: c for c in message["channels"]})
                elif data[0] == MESSAGE_DATA:
                    subscription, log_time = struct.unpack_from("<IQ", data, 1)
                    assert subscription == 1
                    received.append((log_time, orjson.loads(data[13:])))
        assert run.wait() == 0, "".join(run.stderr)
        assert any(f"ws://127.0.0.1:{port}" in line for line in run.stderr)
    assert info["name"] == "bikesim"
    trial = read_trial(tmp_path / "runs" / "viewed" / "P01" / "trial-001.mcap", ["/bike/state"])
    logged = dict(trial.messages["/bike/state"])
    # What came live is what the file holds at those times, under the file's schema.
    for log_time, message in received:
        assert logged[log_time] == message
    topics = {c["topic"] for c in channels.values()}
    assert {"/bike/state", "/traffic/vehicles", "/scene", "/tf", "/trial/events"} <= topics
    assert bike["encoding"] == "json" and bike["schemaEncoding"] == "jsonschema"
    assert orjson.loads(bike["schema"])["title"] == "bikesim.BikeState"


def test_a_live_port_in_use_is_refused_before_any_trial(tmp_path: Path) -> None:
    from tests.conftest import run_cli

    experiment = one_trial_experiment(tmp_path)
    with socket.create_server(("127.0.0.1", 0)) as taken:
        port = taken.getsockname()[1]
        result = run_cli("run", experiment, "--out", tmp_path / "runs", "--live", f"127.0.0.1:{port}")
    assert result.returncode == 2
    (line,) = result.stderr.strip().splitlines()
    assert "--live" in line and "cannot listen there" in line
    assert not (tmp_path / "runs").exists()
