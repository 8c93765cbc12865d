"""``bikesim analyze``: the gap-acceptance analysis of a results table, as printed tables."""

from __future__ import annotations

from collections.abc import Iterator, Sequence
from pathlib import Path
from typing import Any

import orjson
import pandas as pd
from rich.table import Table

from bikesim.errors import InputError
from bikesim.foundation.outputs import check_new_file, check_plot_path
from bikesim.foundation.text import plural
from bikesim.study import analysis


def analysis_tables(path: Path, *, plot: Path | None = None, by: str = "group",
                    power: str | None = None, replicates: int = 200, seed: int = 0,
                    practice: bool = False, json_path: Path | None = None,
                    covariates: Sequence[str] = ()) -> Iterator[Table | str]:
    """What ``bikesim analyze`` prints, in order: a heading line, then the tables (and the
    plot's path when asked). Every option, and whether the table can answer it, is
    checked before anything is yielded: bad input prints nothing."""
    counts = _counts(power) if power is not None else None
    if replicates < 1:
        raise InputError("must be at least 1", field="--replicates", value=replicates,
                         has_value=True)
    analysis.check_seed(seed)
    if plot is not None:
        check_plot_path(plot)
    if json_path is not None:
        check_new_file(json_path, "--json")
    frame, left_out = analysed_trials(analysis.read_results(path), path, practice)
    left_out = f" ({left_out})" if left_out else ""
    if by != "group":
        if by not in frame.columns:
            raise InputError(f"is not a column of the results ({', '.join(map(str, frame.columns))})",
                             field="--by", value=by, has_value=True)
        frame = frame.assign(group=frame[by].astype(str))
    analysis.check_covariates(frame, covariates)
    groups = analysis.judgements(frame)["group"].nunique()
    if counts is not None and groups != 2:
        raise InputError(f"compares two groups; the results hold {groups} (by {by})",
                         field="--power", value=power, has_value=True)
    report = analysis.analysis_report(frame)
    yield (f"{path}: {plural(len(frame), 'trial')}{left_out}, "
           f"{plural(frame['participant'].nunique(), 'participant')}, groups by {by}")
    yield _table("acceptance by gap size: share of gaps taken [95 % Wilson interval]",
                 report["acceptance_curve"],
                 {"group": "group", "gap_low": "from [s]", "gap_high": "to [s]", "n": "judged",
                  "share": "taken", "ci_low": "low", "ci_high": "high"})
    yield _table("critical gap, logistic regression (GEE, participants as clusters) [s]",
                 report["logistic_critical_gap"],
                 {"group": "group", "n_participants": "participants", "n_judgements": "judged",
                  "t_c": "t_c", "ci_low": "95 % low", "ci_high": "95 % high", "note": "note"})
    mixed = analysis.mixed_critical_gap(frame, seed, covariates)
    yield _table("critical gap, mixed-effects logistic regression (random intercept per "
                 "participant; 95 % credible intervals of the variational posterior) [s]", mixed,
                 {"group": "group", "n_participants": "participants", "median": "median",
                  "ci_low": "95 % low", "ci_high": "95 % high", "between_sd": "SD between",
                  "sd_low": "SD low", "sd_high": "SD high", "decision_noise": "noise",
                  "note": "note"})
    yield _table("critical gap, Raff's method [s]", report["raff_critical_gap"],
                 {"group": "group", "t_c": "t_c", "n_accepted": "taken", "n_rejected": "let go",
                  "note": "note"})
    yield _table("critical gap, Troutbeck's maximum likelihood (log-normal) [s]",
                 report["troutbeck_critical_gap"],
                 {"group": "group", "median": "median", "ci_low": "95 % low", "ci_high": "95 % high",
                  "mean": "mean", "sigma": "sigma (log)", "n_trials": "trials",
                  "n_dropped_inconsistent": "dropped", "note": "note"})
    measures = report["by_group_measures"]
    yield _table("time to spare and start delay [s], collisions", measures,
                 {"group": "group", "n_trials": "trials", "time_to_spare_mean": "spare mean",
                  "time_to_spare_sd": "spare SD", "time_to_spare_ci_low": "spare low",
                  "time_to_spare_ci_high": "spare high", "start_delay_mean": "delay mean",
                  "start_delay_sd": "delay SD", "start_delay_ci_low": "delay low",
                  "start_delay_ci_high": "delay high", "collision_rate": "collision rate",
                  "collision_ci_low": "low", "collision_ci_high": "high"})
    yield _table("time to spare and start delay against the accepted gap: measure = a + b·gap "
                 "(participants as clusters)", analysis.measures_by_gap(frame),
                 {"group": "group", "measure": "measure", "n_trials": "trials",
                  "intercept": "a [s]", "slope": "b [s/s]", "slope_low": "b low",
                  "slope_high": "b high", "note": "note"})
    yield _table(f"tight fits: crossings with under {analysis.significant(analysis.TIGHT_FIT)} s "
                 "to spare [95 % Wilson interval]", analysis.tight_fits(frame),
                 {"group": "group", "n_trials": "trials", "n_tight": "tight", "share": "share",
                  "ci_low": "low", "ci_high": "high", "note": "note"})
    outcomes = [c for c in measures.columns if c.startswith("outcome_")]
    yield _table("outcomes (trials)", measures,
                 {"group": "group", **{c: c.removeprefix("outcome_") for c in outcomes}})
    if all(column in frame.columns for column in analysis.WAITING_COLUMNS):
        yield _table("waiting at the kerb, Kaplan–Meier (timeouts and aborts censored) [s]",
                     analysis.kaplan_meier_waiting(frame),
                     {"group": "group", "n_trials": "trials", "n_censored": "censored",
                      "median": "median", "ci_low": "95 % low", "ci_high": "95 % high",
                      "note": "note"})
        logrank = analysis.logrank_waiting(frame)
        yield (f"log-rank test of equal waiting: chi2 {analysis.significant(logrank['statistic'])}"
               f", df {logrank['df']}, p {analysis.significant(logrank['p'])} {logrank['note']}")
        yield _table("waiting at the kerb, Cox model (participants as clusters; hazard ratio "
                     "> 1: starts sooner)", analysis.cox_waiting(frame, covariates),
                     {"covariate": "covariate", "hazard_ratio": "hazard ratio", "ci_low": "95 % low",
                      "ci_high": "95 % high", "p": "p", "ph_p": "PH check p", "note": "note"})
    if json_path is not None:
        write_json(analysis.estimates(frame, seed, covariates, mixed), json_path)
        yield f"estimates: {json_path}"
    if plot is not None:
        analysis.plot_acceptance(frame, plot)
        yield f"plot: {plot}"
    if counts is not None:
        table = analysis.power_by_resampling(frame, counts, replicates, seed)
        yield _table(f"power to tell the critical gaps apart at alpha 0.05 ({replicates} resamples "
                     "of these participants per count)", table,
                     {"n_participants": "participants per group", "detected_share": "detected",
                      "ci_low": "low", "ci_high": "high", "n_failed": "fits failed"})


def analysed_trials(frame: pd.DataFrame, path: Path, practice: bool) -> tuple[pd.DataFrame, str]:
    """The trials to analyse, without practice trials unless ``practice``, and a phrase
    saying how many were left out ("" when none were)."""
    if practice or "block_kind" not in frame.columns:
        return frame, ""
    test = frame[frame["block_kind"] != "practice"]
    if len(test) == 0:
        raise InputError("holds practice trials only; give --practice to analyse them", file=path)
    return test, (f"{len(frame) - len(test)} practice trials left out" if len(test) < len(frame)
                  else "")


def write_json(estimates: dict[str, Any], path: Path) -> None:
    """Write ``estimates`` to ``path`` as indented JSON, whole or not at all (a temporary
    file beside it, renamed into place)."""
    partial = path.with_name(f".{path.name}.partial")
    try:
        partial.write_bytes(orjson.dumps(estimates, option=orjson.OPT_INDENT_2))
        partial.replace(path)
    except OSError as exc:
        partial.unlink(missing_ok=True)
        raise InputError(f"cannot write the estimates ({exc.strerror or exc})", file=path) from None


def _counts(text: str) -> list[int]:
    try:
        counts = [int(part) for part in text.split(",")]
    except ValueError:
        counts = []
    if not counts or any(n < 2 for n in counts):
        raise InputError("must be participant counts of at least 2, separated by commas (10,20,40)",
                         field="--power", value=text, has_value=True)
    return counts


def _table(title: str, frame: pd.DataFrame, columns: dict[str, str]) -> Table:
    table = Table(*columns.values(), title=title)
    for row in frame.to_dict("records"):  # keeps each column's type (counts stay integers)
        table.add_row(*(_cell(row.get(name)) for name in columns))
    return table


def _cell(value: Any) -> str:
    """A table cell: a number to :data:`analysis.SIGNIFICANT_DIGITS` significant digits
    (never a raw float), a count as it is, "—" for none."""
    if value is None:
        return "—"
    if isinstance(value, float):  # numpy's float64 too
        return analysis.significant(value)
    return str(value)


