"""Many trials at once: a participant's or an experiment's folder as one row per trial."""

from __future__ import annotations

from collections.abc import Iterable
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import pandas as pd

from bikesim.errors import InputError, TrialFileError
from bikesim.review.record import summary_record
from bikesim.review.trial import TrialView, open_trial

TRIAL_PATTERN = "trial-*.mcap"
PARTIAL_PATTERN = "trial-*.mcap.partial"


@dataclass(frozen=True)
class TrialFiles:
    """The finished trial files under a folder and the unfinished (``.partial``) ones."""

    finished: list[Path]
    partial: list[Path]


def find_trials(folder: Path) -> TrialFiles:
    """Every ``trial-*.mcap`` under ``folder`` (recursively), and the ``.partial`` files
    left by trials that did not finish, each sorted by path."""
    if not folder.is_dir():
        raise InputError("no such folder", file=folder)
    finished = sorted(p for p in folder.rglob(TRIAL_PATTERN) if p.is_file())
    partial = sorted(p for p in folder.rglob(PARTIAL_PATTERN) if p.is_file())
    return TrialFiles(finished, partial)


def trial_record(view: TrialView) -> dict[str, Any]:
    """One trial file's measures as flat columns (:func:`summary_record`) and its path."""
    return {**summary_record(view.metadata, view.summary), "file": str(view.path)}


def open_trials(paths: Iterable[Path]) -> list[TrialView]:
    """Open every file (a :class:`TrialFileError` for the first that is not a finished bikesim
    trial), sorted by experiment, participant and trial index."""
    views, damaged = open_readable_trials(paths)
    if damaged:
        raise damaged[0]
    return views


def open_readable_trials(paths: Iterable[Path]) -> tuple[list[TrialView], list[TrialFileError]]:
    """Open every file: the finished bikesim trials sorted by experiment, participant and
    trial index, and, in the order given, why each of the others could not be read (one
    damaged file does not hide the good ones)."""
    views, damaged = [], []
    for path in paths:
        try:
            views.append(open_trial(path))
        except TrialFileError as exc:
            damaged.append(exc)

    def key(view: TrialView) -> tuple[str, str, int, str]:
        index = view.metadata.get("trial_index", "")
        return (view.metadata.get("experiment", ""), view.metadata.get("participant", ""),
                int(index) if index.isdigit() else -1, str(view.path))

    return sorted(views, key=key), damaged


def trials_table(views: Iterable[TrialView]) -> pd.DataFrame:
    """One row per trial (:func:`trial_record`), in the order given."""
    return pd.DataFrame.from_records([trial_record(view) for view in views])
