"""The replay's clock (:class:`bikesim.display.replay.Playback`): which frame a seek shows,
and when each frame after a control is due, from the definitions in its docstring."""

from __future__ import annotations

import pytest
from hypothesis import given
from hypothesis import strategies as st

from bikesim.display.replay import Playback

PERIOD = 0.017  # s between frames, as a 1 kHz trial's 58.8 Hz view sends them
TIMES = [round(i * PERIOD, 3) for i in range(100)]


def _playing(speed: float = 1.0) -> Playback:
    playback = Playback(list(TIMES), speed)
    playback.start(now=100.0)
    return playback


@given(st.floats(min_value=-1.0, max_value=3.0, allow_nan=False))
def test_a_seek_shows_the_last_frame_at_or_before_its_time(t: float) -> None:
    playback = _playing()
    assert playback.control({"type": "replay_control", "seek": t}, now=101.0)
    at_or_before = [i for i, frame_t in enumerate(TIMES) if frame_t <= t]
    assert playback.next_index == (at_or_before[-1] if at_or_before else 0)
    assert playback.due_in(101.0) == 0.0  # the frame sought is sent at once
    assert playback.touched


def test_frames_are_due_at_their_times_divided_by_the_speed() -> None:
    playback = _playing(speed=2.0)
    playback.next_index = 10
    assert playback.due_in(100.0) == pytest.approx(TIMES[10] / 2.0)


def test_a_new_speed_carries_on_from_where_the_clock_is() -> None:
    playback = _playing(speed=1.0)
    playback.next_index = 50
    # 0.5 s of wall time at 1×: the clock is at 0.5 s of the trial; at 4× from there, frame
    # 50 (0.85 s) is due 0.35 s of the trial later, a quarter of that in wall time.
    playback.control({"type": "replay_control", "speed": 4}, now=100.5)
    assert playback.speed == 4
    assert playback.due_in(100.5) == pytest.approx((TIMES[50] - 0.5) / 4)


def test_pause_sends_nothing_and_play_goes_on_one_frame_later() -> None:
    playback = _playing()
    playback.next_index = 21  # frame 20 is on show
    assert not playback.control({"type": "replay_control", "playing": False}, now=103.0)
    assert not playback.playing and playback.shown_t() == TIMES[20]
    assert not playback.control({"type": "replay_control", "playing": True}, now=250.0)
    assert playback.due_in(250.0) == pytest.approx(TIMES[21] - TIMES[20])


def test_play_at_the_end_starts_again_from_the_first_frame() -> None:
    playback = _playing()
    playback.next_index = len(TIMES)
    playback.playing = False
    assert playback.control({"type": "replay_control", "playing": True}, now=300.0)
    assert playback.next_index == 0 and playback.due_in(300.0) == 0.0


def test_a_trial_without_frames_has_nothing_to_seek_or_start_again() -> None:
    playback = Playback([], 1.0)
    playback.start(now=0.0)
    playback.playing = False
    assert not playback.control({"type": "replay_control", "seek": 1.0, "playing": True}, now=1.0)
    assert playback.next_index == 0 and playback.shown_t() == 0.0


@pytest.mark.parametrize("bad", [{"speed": 0}, {"speed": -1}, {"speed": float("inf")},
                                 {"speed": True}, {"seek": "1.0"}, {"seek": float("nan")},
                                 {"playing": "no"}])
def test_a_control_out_of_range_changes_nothing(bad: dict[str, object]) -> None:
    playback = _playing(speed=1.5)
    playback.next_index = 7
    assert not playback.control({"type": "replay_control", **bad}, now=100.0)
    assert (playback.speed, playback.playing, playback.next_index) == (1.5, True, 7)
