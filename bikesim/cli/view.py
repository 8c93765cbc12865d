"""``bikesim view``: a trial's first-person view, played again from its file."""

from __future__ import annotations

from pathlib import Path
from typing import Annotated

import typer

from bikesim.cli.common import guarded, stderr, stdout


def view(
    trial: Annotated[Path, typer.Argument(help="A trial-NNN.mcap file run with --view.")],
    port: Annotated[str, typer.Option(
        help="Serve the view at [HOST:]PORT (HOST defaults to 127.0.0.1).")] = "8766",
    speed: Annotated[float, typer.Option(
        help="Times real time to start at (0.5: half speed); the page's bar changes it.")] = 1.0,
) -> None:
    """Play a trial's first-person view from its file, as the participant saw it: open the
    address it prints in a browser; the trial plays once a page has joined. The page's bar
    plays, pauses, seeks on a timeline, sets the speed and switches between the rider's eye
    and a free camera (drag to orbit, right-drag to pan, wheel to zoom). Left alone, the
    replay ends after its last frame; once the bar was used it stays open, paused at the
    end, until Ctrl-C closes it."""
    def action() -> None:
        from bikesim.display.replay import replay

        played = replay(trial, port, speed,
                        ready=lambda url: stdout.print(f"replaying {trial} at {url}"),
                        waiting=lambda: stderr.print("waiting for a browser to open the view …"))
        stdout.print(f"{'closed after' if played.closed else 'played'} {played.frames} frames")
    guarded(action)
