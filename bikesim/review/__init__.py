"""Reviewing trials: summaries, tables, plots and exports read back from trial files.

``open_trial(path)`` returns a :class:`~bikesim.review.trial.TrialView`. pandas is
imported only when one of these is first used, so that ``bikesim run``, which
needs the results tables of :mod:`bikesim.review.tables` alone, does not pay for it.
"""

from __future__ import annotations

from typing import TYPE_CHECKING, Any

if TYPE_CHECKING:
    from bikesim.review.trial import TrialView, open_trial

__all__ = ["TrialView", "open_trial"]


def __getattr__(name: str) -> Any:
    if name in __all__:
        from bikesim.review import trial

        return getattr(trial, name)
    raise AttributeError(f"module {__name__!r} has no attribute {name!r}")
