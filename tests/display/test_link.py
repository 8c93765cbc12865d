"""Where the view is served: ``[HOST:]PORT``, refused as bad input when it cannot be bound."""

from __future__ import annotations

import socket

import pytest

from bikesim.display.link import DEFAULT_HOST, listening_socket, parse_view_address
from bikesim.errors import InputError


@pytest.mark.parametrize(("address", "expected"), [
    ("8766", (DEFAULT_HOST, 8766)),
    ("0.0.0.0:8766", ("0.0.0.0", 8766)),
    ("localhost:0", ("localhost", 0)),
    ("[::1]:9000", ("::1", 9000)),
])
def test_an_address_is_host_and_port_with_loopback_by_default(address: str,
                                                              expected: tuple[str, int]) -> None:
    assert parse_view_address(address) == expected


@pytest.mark.parametrize("address", ["", "host:", ":80", "80000", "a:b:80", "http://x:80"])
def test_anything_else_is_refused_with_the_form_it_should_have(address: str) -> None:
    with pytest.raises(InputError, match=r"\[HOST:\]PORT") as caught:
        parse_view_address(address)
    assert caught.value.field == "--view"


def test_a_port_in_use_and_an_unknown_host_are_bad_input() -> None:
    taken = socket.create_server(("127.0.0.1", 0))
    try:
        port = taken.getsockname()[1]
        with pytest.raises(InputError, match="cannot listen there"):
            listening_socket(f"127.0.0.1:{port}", "--view")
    finally:
        taken.close()
    with pytest.raises(InputError, match="cannot resolve the host"):
        listening_socket("no-such-host.invalid:8766", "--view")
    free = listening_socket("127.0.0.1:0", "--view")
    try:
        assert free.getsockname()[0] == "127.0.0.1" and free.getsockname()[1] > 0
    finally:
        free.close()
