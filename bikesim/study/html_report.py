"""``bikesim report``: a study's analysis as one self-contained HTML file to send a colleague.

The file holds every table of the analysis (:mod:`bikesim.study.analysis`), its figures as
inline SVG (matplotlib), a methods section with each measure's definition and each model
with its citation, the experiment as resolved, the seed, the versions of bikesim, SUMO and
the statistics libraries, and a plain list of what could not be estimated and why. It
loads nothing from anywhere (no script, no font, no image file), so it opens offline in any
browser.
"""

from __future__ import annotations

import html
import math
import tempfile
from collections.abc import Sequence
from dataclasses import dataclass
from datetime import UTC, datetime
from importlib import metadata
from pathlib import Path
from typing import Any

import numpy as np
import orjson
import pandas as pd

from bikesim.errors import BikesimError, InputError
from bikesim.foundation.outputs import check_new_file
from bikesim.study import analysis
from bikesim.study.report import analysed_trials

RESULTS_FILE = "results.parquet"
BATCH_FILE = "batch.json"
VERSIONED = ("bikesim", "eclipse-sumo", "libsumo", "statsmodels", "lifelines", "numpy", "scipy",
             "pandas", "matplotlib", "pyarrow")
"""The distributions whose versions the report gives (those that compute its numbers)."""


@dataclass
class Study:
    """What a report is made from: the trials, where they came from and the experiment."""

    frame: pd.DataFrame
    source: Path
    experiment: dict[str, Any] | None
    experiment_note: str
    left_out: str = ""


def results_path(source: Path) -> Path:
    """The results table of ``source``: the file itself, or a batch folder's results.parquet."""
    if source.is_dir():
        path = source / RESULTS_FILE
        if not path.is_file():
            raise InputError(f"holds no {RESULTS_FILE}: give a batch folder, a batch's "
                             f"{RESULTS_FILE} or the table of `bikesim review DIR --parquet`",
                             file=source)
        return path
    return source


def load_study(source: Path, practice: bool = False) -> Study:
    """The trials of ``source`` (a results table, or a batch folder) without practice trials
    (unless ``practice``), and the experiment as resolved: from the batch's batch.json
    (the experiment file it names, loaded again) or from the first trial file the table
    names (its resolved-experiment attachment)."""
    path = results_path(source)
    frame, left_out = analysed_trials(analysis.read_results(path), path, practice)
    experiment, note = _experiment(path, frame)
    return Study(frame, path, experiment, note, left_out)


def _experiment(path: Path, frame: pd.DataFrame) -> tuple[dict[str, Any] | None, str]:
    batch = path.parent / BATCH_FILE
    if batch.is_file():
        try:
            declared = orjson.loads(batch.read_bytes())
            from bikesim.protocol.load import load_experiment

            loaded = load_experiment(Path(declared["experiment"]),
                                     population_size=int(declared["participants"]))
        except (OSError, orjson.JSONDecodeError, KeyError, TypeError, ValueError,
                BikesimError) as exc:
            return None, (f"the experiment named by {batch} cannot be loaded again "
                          f"({str(exc).splitlines()[0] if str(exc) else type(exc).__name__})")
        resolved: dict[str, Any] = loaded.experiment.model_dump(mode="json")
        return resolved, f"loaded again from {declared['experiment']} (named by {batch})"
    if "file" in frame.columns:
        from bikesim.review.trial import open_trial

        for name in frame["file"].dropna().astype(str):
            try:
                return open_trial(Path(name)).experiment, f"as resolved in the trial file {name}"
            except BikesimError:
                continue
        return None, "no trial file the table names can be read"
    return None, "the results table names no experiment file and no trial file"


def versions() -> dict[str, str]:
    """The installed version of each of :data:`VERSIONED` ("not installed" if absent)."""
    found = {}
    for name in VERSIONED:
        try:
            found[name] = metadata.version(name)
        except metadata.PackageNotFoundError:
            found[name] = "not installed"
    return found


# --- figures ----------------------------------------------------------------------------

def _svg(draw: Any) -> str:
    """The SVG text that ``draw(path)`` writes, without its XML prologue (for inline use)."""
    with tempfile.TemporaryDirectory() as folder:
        path = Path(folder) / "figure.svg"
        draw(path)
        text = path.read_text(encoding="utf-8")
    return text[text.index("<svg"):]


def _figure(draw_on_axes: Any) -> Any:
    def draw(path: Path) -> None:
        import matplotlib

        matplotlib.use("Agg")
        import matplotlib.pyplot as plt

        figure, axes = plt.subplots(figsize=(8.0, 4.5), layout="constrained")
        try:
            draw_on_axes(axes)
            figure.savefig(path)
        finally:
            plt.close(figure)
    return draw


def _waiting_figure(frame: pd.DataFrame) -> Any:
    table = analysis.waiting_times(frame)

    def draw(axes: Any) -> None:
        for i, (group, part) in enumerate(sorted(table.groupby("group"), key=lambda g: str(g[0]))):
            if len(part) == 0:
                continue
            fitter = analysis.kaplan_meier_fitter(part)
            curve = fitter.survival_function_.iloc[:, 0]
            band = fitter.confidence_interval_
            colour = f"C{i % 10}"
            axes.step(curve.index, curve.to_numpy(), where="post", color=colour,
                      label=f"{group}: share still waiting (Kaplan–Meier)")
            axes.fill_between(band.index, band.iloc[:, 0].to_numpy(), band.iloc[:, 1].to_numpy(),
                              step="post", color=colour, alpha=0.2, linewidth=0,
                              label=f"{group}: 95 % band")
            censored = part[part["crossed"] == 0]["waiting"].to_numpy(np.float64)
            if len(censored):
                axes.plot(censored, fitter.survival_function_at_times(censored).to_numpy(),
                          "|", color=colour, markersize=10, label=f"{group}: censored")
        axes.axhline(0.5, color="0.6", linestyle=":", linewidth=0.8)
        axes.set_xlabel("time at the kerb [s]")
        axes.set_ylabel("share still waiting [–]")
        axes.set_ylim(-0.02, 1.02)
        axes.grid(True, linewidth=0.3)
        axes.legend(loc="upper right", fontsize="small")
    return _figure(draw)


def _spare_figure(frame: pd.DataFrame) -> Any:
    gap = analysis.accepted_gaps(frame)
    spare = pd.to_numeric(frame["time_to_spare"], errors="coerce").to_numpy(np.float64)
    labels = analysis.group_labels(frame).to_numpy()
    lines = analysis.measures_by_gap(frame)
    lines = lines[lines["measure"] == "time_to_spare"].set_index("group")

    def draw(axes: Any) -> None:
        for i, group in enumerate(sorted(set(labels))):
            use = (labels == group) & np.isfinite(gap) & np.isfinite(spare)
            colour, marker = f"C{i % 10}", analysis.MARKERS[i % len(analysis.MARKERS)]
            axes.plot(gap[use], spare[use], marker, color=colour, alpha=0.4, markersize=4,
                      linestyle="none", label=f"{group}: trials")
            if group in lines.index and not lines.loc[group, "note"]:
                x = np.array([gap[use].min(), gap[use].max()])
                axes.plot(x, lines.loc[group, "intercept"] + lines.loc[group, "slope"] * x,
                          color=colour, label=f"{group}: least-squares line")
        axes.axhline(analysis.TIGHT_FIT, color="0.5", linestyle="--", linewidth=0.8,
                     label=f"tight fit: under {analysis.significant(analysis.TIGHT_FIT)} s")
        bottom, top = axes.get_ylim()
        axes.set_ylim(min(bottom, 0.0), max(top, analysis.TIGHT_FIT + 0.5))  # the 1 s line shows
        axes.set_xlabel("accepted gap [s]")
        axes.set_ylabel("time to spare [s]")
        axes.grid(True, linewidth=0.3)
        axes.legend(loc="upper left", fontsize="small")
    return _figure(draw)


# --- the page ---------------------------------------------------------------------------

STYLE = """
body { font-family: system-ui, sans-serif; max-width: 62rem; margin: 2rem auto; padding: 0 1rem;
       color: #222; line-height: 1.45; }
table { border-collapse: collapse; margin: 0.5rem 0 1.5rem; font-size: 0.9rem; }
th, td { border: 1px solid #ccc; padding: 0.2rem 0.5rem; text-align: right; }
th { background: #f2f2f2; } td.text { text-align: left; }
figure { margin: 1rem 0 2rem; } figure svg { max-width: 100%; height: auto; }
figcaption { font-size: 0.9rem; color: #444; }
pre { background: #f7f7f7; padding: 0.75rem; overflow-x: auto; font-size: 0.8rem; }
.not-estimable li { margin-bottom: 0.25rem; }
"""

METHODS = [
    ("Gap", "the time from one vehicle's rear leaving the conflict point (where the rider's "
     "path meets the lane) to the next vehicle's front reaching any conflict point; the lag is "
     "the time from the trial start to the first vehicle arriving. Every gap presented before "
     "the bicycle started is judged: accepted (the one during which it started) or rejected."),
    ("Critical gap", "the gap a rider accepts half the time. Its median over a group is "
     "estimated four ways: (1) a logistic regression with a random intercept per participant "
     "(GLMM; Breslow and Clayton 1993), fitted by statsmodels' BinomialBayesMixedGLM with its "
     "mean-field variational approximation (Blei, Kucukelbir and McAuliffe 2017); its intervals "
     "are 95 % credible intervals of that approximate posterior, not confidence intervals, and "
     "the approximation tends to make them narrow. It also gives the SD of the critical gaps "
     "between participants. (2) The 50 % point of a population-averaged logistic regression by "
     "generalized estimating equations (GEE; Liang and Zeger 1986), participants weighted "
     "equally (Williamson, Datta and Satten 2003), with a delta-method 95 % confidence "
     "interval. (3) Raff's method (Raff and Hart 1950): where the count of accepted gaps "
     "shorter than t meets the count of rejected gaps longer than t; no interval. (4) "
     "Troutbeck's (1992) maximum likelihood of a log-normal distribution of critical gaps "
     "from each trial's accepted and largest rejected gap; Wald interval of the median."),
    ("Waiting time", "the time from the trial start to the bicycle's speed passing 0.1 m/s. "
     "A trial that ended without a start (a timeout, an abort) is right-censored at its "
     "duration, never dropped. Kaplan–Meier (1958) curves with 95 % exponential Greenwood "
     "bands and their medians (interval: Brookmeyer and Crowley 1982); the log-rank test "
     "(Mantel 1966); a Cox (1972) proportional-hazards model with the participants as "
     "clusters (robust covariance), a hazard ratio above 1 meaning an earlier start, and the "
     "Grambsch and Therneau (1994) test of proportional hazards on the scaled Schoenfeld "
     "residuals against the rank of time (lifelines)."),
    ("Start delay", "the time from the lead vehicle of the accepted gap passing to the bicycle "
     "starting to move (speed above 0.1 m/s)."),
    ("Time to spare", "the time from the bicycle's rear wheel clearing a lane to the next "
     "vehicle's front reaching the conflict point; the smallest over the lanes. A tight fit is "
     "a crossing with under 1 s to spare (Plumert, Kearney and Cremer 2004); its share has a "
     "95 % Wilson (1927) interval. Time to spare and start delay are regressed on the accepted "
     "gap per group by least squares with participant-clustered 95 % intervals."),
    ("Collision", "a trial in which the bicycle and a vehicle overlapped; the rate is per trial "
     "with a 95 % Wilson interval."),
]

REFERENCES = [
    "Blei, D. M., Kucukelbir, A. and McAuliffe, J. D. (2017). Variational inference: a review "
    "for statisticians. Journal of the American Statistical Association 112(518), 859–877.",
    "Breslow, N. E. and Clayton, D. G. (1993). Approximate inference in generalized linear mixed "
    "models. Journal of the American Statistical Association 88(421), 9–25.",
    "Brookmeyer, R. and Crowley, J. (1982). A confidence interval for the median survival time. "
    "Biometrics 38(1), 29–41.",
    "Cox, D. R. (1972). Regression models and life-tables. Journal of the Royal Statistical "
    "Society B 34(2), 187–220.",
    "Grambsch, P. M. and Therneau, T. M. (1994). Proportional hazards tests and diagnostics "
    "based on weighted residuals. Biometrika 81(3), 515–526.",
    "Kaplan, E. L. and Meier, P. (1958). Nonparametric estimation from incomplete observations. "
    "Journal of the American Statistical Association 53(282), 457–481.",
    "Liang, K.-Y. and Zeger, S. L. (1986). Longitudinal data analysis using generalized linear "
    "models. Biometrika 73(1), 13–22.",
    "Mantel, N. (1966). Evaluation of survival data and two new rank order statistics arising "
    "in its consideration. Cancer Chemotherapy Reports 50(3), 163–170.",
    "Plumert, J. M., Kearney, J. K. and Cremer, J. F. (2004). Children's perception of gap "
    "affordances: bicycling across traffic-filled intersections in an immersive virtual "
    "environment. Child Development 75(4), 1243–1253.",
    "Raff, M. S. and Hart, J. W. (1950). A volume warrant for urban stop signs. Eno Foundation "
    "for Highway Traffic Control, Saugatuck, CT.",
    "Troutbeck, R. J. (1992). Estimating the critical acceptance gap from traffic movements. "
    "Physical Infrastructure Centre, QUT, Research Report 92-5.",
    "Williamson, J. M., Datta, S. and Satten, G. A. (2003). Marginal analyses of clustered data "
    "when cluster size is informative. Biometrics 59(1), 36–42.",
    "Wilson, E. B. (1927). Probable inference, the law of succession, and statistical "
    "inference. Journal of the American Statistical Association 22(158), 209–212.",
]


def _cell(value: Any) -> str:
    if value is None or (isinstance(value, float) and math.isnan(value)):
        return "<td>—</td>"
    if isinstance(value, float):
        return f"<td>{html.escape(analysis.significant(value))}</td>"
    if isinstance(value, int | np.integer):
        return f"<td>{value}</td>"
    return f'<td class="text">{html.escape(str(value))}</td>'


def _table(title: str, frame: pd.DataFrame, columns: dict[str, str], anchor: str) -> str:
    head = "".join(f"<th>{html.escape(label)}</th>" for label in columns.values())
    rows = "".join("<tr>" + "".join(_cell(row.get(name)) for name in columns) + "</tr>"
                   for row in frame.to_dict("records"))
    return (f'<h3 id="{anchor}">{html.escape(title)}</h3>\n'
            f'<table data-table="{anchor}"><thead><tr>{head}</tr></thead>'
            f"<tbody>{rows}</tbody></table>\n")


def _not_estimable(estimates: dict[str, Any], frame: pd.DataFrame) -> list[tuple[str, str]]:
    """(what, why) for every estimate the data could not give."""
    found = [(key, reason) for key, reason in estimates["not_estimable"].items()]
    for table, name in ((analysis.measures_by_gap(frame), "line against the accepted gap"),
                        (analysis.tight_fits(frame), "share of tight fits")):
        for row in table.to_dict("records"):
            if str(row["note"]).startswith(analysis.NOT_ESTIMABLE):
                what = f"{name}, {row['group']}" + (f", {row['measure']}" if "measure" in row else "")
                found.append((what, str(row["note"])))
    return found


def render(study: Study, seed: int = 0, covariates: Sequence[str] = ()) -> str:
    """The report of ``study`` as one HTML document (``seed`` draws the GLMM's intervals)."""
    frame = study.frame
    mixed = analysis.mixed_critical_gap(frame, seed, covariates)
    estimates = analysis.estimates(frame, seed, covariates, mixed)
    report = analysis.analysis_report(frame)
    has_waits = all(column in frame.columns for column in analysis.WAITING_COLUMNS)
    parts: list[str] = []
    title = "Gap-acceptance study report"
    name = (study.experiment or {}).get("name") or (
        str(frame["experiment"].dropna().iloc[0]) if "experiment" in frame.columns
        and frame["experiment"].notna().any() else study.source.name)
    parts.append(f"<h1>{html.escape(title)}: {html.escape(str(name))}</h1>")
    experiment_seed = (study.experiment or {}).get("seed", "not known")
    parts.append(
        "<p>" + html.escape(f"{len(frame)} trials of {frame['participant'].nunique()} "
                            f"participants from {study.source}"
                            + (f" ({study.left_out})" if study.left_out else "")
                            + f"; experiment seed {experiment_seed}"
                            + f"; analysis seed {seed}; written "
                            + datetime.now(UTC).strftime("%Y-%m-%d %H:%M UTC")) + ".</p>")

    unknown = _not_estimable(estimates, frame)
    if study.experiment is None:
        unknown.append(("the experiment as resolved", study.experiment_note))
    parts.append('<h2 id="not-estimable">What could not be estimated</h2>')
    if unknown:
        parts.append('<ul class="not-estimable">' + "".join(
            f"<li><b>{html.escape(what)}</b>: {html.escape(why)}</li>" for what, why in unknown)
            + "</ul>")
    else:
        parts.append("<p>Everything below could be estimated.</p>")

    parts.append('<h2 id="figures">Figures</h2>')
    figures = [("acceptance", "Share of gaps accepted by gap size, with 95 % Wilson intervals, "
                "the logistic GEE fit with its 95 % band and the critical gap of each group.",
                lambda path: analysis.plot_acceptance(frame, path))]
    if has_waits:
        figures.append(("waiting", "Share of trials still waiting at the kerb against time "
                        "(Kaplan–Meier), with 95 % bands; ticks mark censored trials.",
                        _waiting_figure(frame)))
    figures.append(("time-to-spare", "Time to spare against the accepted gap, per trial, with "
                    "each group's least-squares line and the 1 s tight-fit line.",
                    _spare_figure(frame)))
    for anchor, caption, draw in figures:
        parts.append(f'<figure id="figure-{anchor}" data-figure="{anchor}">{_svg(draw)}'
                     f"<figcaption>{html.escape(caption)}</figcaption></figure>")

    parts.append('<h2 id="tables">Tables</h2>')
    parts.append(_table("Critical gap, mixed-effects logistic regression [s] (95 % credible "
                        "intervals)", mixed,
                        {"group": "group", "n_participants": "participants", "median": "median",
                         "ci_low": "low", "ci_high": "high", "between_sd": "SD between",
                         "sd_low": "SD low", "sd_high": "SD high",
                         "decision_noise": "decision noise", "note": "note"}, "glmm"))
    parts.append(_table("Critical gap, logistic GEE [s]", report["logistic_critical_gap"],
                        {"group": "group", "n_participants": "participants",
                         "n_judgements": "gaps judged", "t_c": "t_c", "ci_low": "low",
                         "ci_high": "high", "note": "note"}, "gee"))
    parts.append(_table("Critical gap, Raff's method [s]", report["raff_critical_gap"],
                        {"group": "group", "t_c": "t_c", "n_accepted": "accepted",
                         "n_rejected": "rejected", "note": "note"}, "raff"))
    parts.append(_table("Critical gap, Troutbeck's maximum likelihood [s]",
                        report["troutbeck_critical_gap"],
                        {"group": "group", "median": "median", "ci_low": "low", "ci_high": "high",
                         "sigma": "sigma (log)", "n_trials": "trials", "note": "note"},
                        "troutbeck"))
    parts.append(_table("Acceptance by gap size", report["acceptance_curve"],
                        {"group": "group", "gap_low": "from [s]", "gap_high": "to [s]",
                         "n": "judged", "share": "accepted", "ci_low": "low", "ci_high": "high"},
                        "acceptance"))
    if has_waits:
        parts.append(_table("Waiting at the kerb, Kaplan–Meier median [s]",
                            analysis.kaplan_meier_waiting(frame),
                            {"group": "group", "n_trials": "trials", "n_censored": "censored",
                             "median": "median", "ci_low": "low", "ci_high": "high",
                             "note": "note"}, "km"))
        logrank = analysis.logrank_waiting(frame)
        parts.append("<p>" + html.escape(
            f"Log-rank test of equal waiting: χ² {analysis.significant(logrank['statistic'])}, "
            f"df {logrank['df']}, p {analysis.significant(logrank['p'])}"
            + (f" ({logrank['note']})" if logrank["note"] else "")) + ".</p>")
        parts.append(_table("Waiting at the kerb, Cox model", analysis.cox_waiting(frame, covariates),
                            {"covariate": "covariate", "hazard_ratio": "hazard ratio",
                             "ci_low": "low", "ci_high": "high", "p": "p",
                             "ph_p": "proportional hazards p", "note": "note"}, "cox"))
    measures = report["by_group_measures"]
    parts.append(_table("Time to spare, start delay [s] and collisions", measures,
                        {"group": "group", "n_trials": "trials",
                         "time_to_spare_mean": "spare mean", "time_to_spare_ci_low": "low",
                         "time_to_spare_ci_high": "high", "start_delay_mean": "delay mean",
                         "start_delay_ci_low": "low", "start_delay_ci_high": "high",
                         "collision_rate": "collision rate", "collision_ci_low": "low",
                         "collision_ci_high": "high"}, "measures"))
    parts.append(_table("Time to spare and start delay against the accepted gap",
                        analysis.measures_by_gap(frame),
                        {"group": "group", "measure": "measure", "n_trials": "trials",
                         "intercept": "a [s]", "slope": "b [s/s]", "slope_low": "b low",
                         "slope_high": "b high", "note": "note"}, "by-gap"))
    parts.append(_table("Tight fits: under 1 s to spare", analysis.tight_fits(frame),
                        {"group": "group", "n_trials": "trials", "n_tight": "tight",
                         "share": "share", "ci_low": "low", "ci_high": "high", "note": "note"},
                        "tight-fits"))
    outcomes = [c for c in measures.columns if c.startswith("outcome_")]
    parts.append(_table("Outcomes (trials)", measures,
                        {"group": "group", **{c: c.removeprefix("outcome_") for c in outcomes}},
                        "outcomes"))

    parts.append('<h2 id="methods">Methods</h2><dl>' + "".join(
        f"<dt><b>{html.escape(term)}</b></dt><dd>{html.escape(text)}</dd>"
        for term, text in METHODS) + "</dl>")
    parts.append('<h3 id="references">References</h3><ol>'
                 + "".join(f"<li>{html.escape(item)}</li>" for item in REFERENCES) + "</ol>")

    parts.append('<h2 id="experiment">The experiment as resolved</h2>')
    parts.append(f"<p>{html.escape(study.experiment_note)}.</p>")
    if study.experiment is not None:
        text = orjson.dumps(study.experiment, option=orjson.OPT_INDENT_2).decode()
        parts.append(f'<pre id="experiment-resolved">{html.escape(text)}</pre>')
    parts.append('<h2 id="versions">Versions</h2><table data-table="versions"><tbody>' + "".join(
        f'<tr><td class="text">{html.escape(name)}</td><td class="text">{html.escape(version)}</td></tr>'
        for name, version in versions().items()) + "</tbody></table>")
    parts.append('<h2 id="estimates">Every estimate (as <code>bikesim analyze --json</code> '
                 "writes it)</h2>")
    parts.append('<pre id="estimates-json">' + html.escape(
        orjson.dumps(estimates, option=orjson.OPT_INDENT_2).decode()) + "</pre>")
    body = "\n".join(parts)
    return (f'<!DOCTYPE html>\n<html lang="en"><head><meta charset="utf-8">'
            f"<title>{html.escape(title)}: {html.escape(str(name))}</title>"
            f"<style>{STYLE}</style></head>\n<body>\n{body}\n</body></html>\n")


def write_report(source: Path, out: Path, *, seed: int = 0, practice: bool = False,
                 covariates: Sequence[str] = ()) -> Path:
    """Write the report of ``source`` to ``out``, whole or not at all."""
    if out.suffix.lower() not in (".html", ".htm"):
        raise InputError("must end in .html", field="--out", value=str(out), has_value=True)
    check_new_file(out, "--out")
    analysis.check_seed(seed)
    study = load_study(source, practice)
    analysis.check_covariates(study.frame, covariates)
    text = render(study, seed, covariates)
    partial = out.with_name(f".{out.name}.partial")
    try:
        partial.write_text(text, encoding="utf-8")
        partial.replace(out)
    except OSError as exc:
        partial.unlink(missing_ok=True)
        raise InputError(f"cannot write the report ({exc.strerror or exc})", file=out) from None
    return out
