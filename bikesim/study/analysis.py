"""Gap acceptance of a study's trials: acceptance curves, critical gaps and per-group measures.

The input is one row per trial, from a batch of synthetic riders or from real
participants, with the columns of :data:`RESULT_COLUMNS`:

- ``participant`` (str) and ``group`` (str; a missing group is the one group
  :data:`ALL_GROUPS`), ``trial`` (int), ``outcome`` (str: ``cleared``,
  ``collision``, ``timeout``, ``aborted``, ``error``, ...);
- ``gaps_judged``: every gap presented to the rider [s], in the order they opened
  (NaN for an open-ended one: no vehicle closed it), and ``gaps_accepted``: whether
  the rider took each (at most one True, the last); a list or a numpy array each
  (parquet reads them back as arrays);
- ``time_to_spare`` [s] and ``start_delay`` [s] (NaN when there is none), and
  ``collisions`` (a count).

Every gap is in seconds and every interval is a 95 % one. Each table has one row
per group (groups in sorted order) unless its function says otherwise.

Critical gaps are estimated three ways, since each answers a slightly different
question: the 50 % point of a population-averaged logistic regression
(:func:`logistic_critical_gap`), Raff's (1950) crossing of accepted and rejected
counts (:func:`raff_critical_gap`) and Troutbeck's (1992) maximum-likelihood
log-normal distribution of critical gaps (:func:`troutbeck_critical_gap`).

References:
    Raff, M. S. and Hart, J. W. (1950). A volume warrant for urban stop signs. Eno
    Foundation for Highway Traffic Control, Saugatuck, CT.
    Troutbeck, R. J. (1992). Estimating the critical acceptance gap from traffic
    movements. Physical Infrastructure Centre, Queensland University of Technology,
    Research Report 92-5.
    Williamson, J. M., Datta, S. and Satten, G. A. (2003). Marginal analyses of clustered
    data when cluster size is informative. Biometrics 59(1), 36–42.
    Liang, K.-Y. and Zeger, S. L. (1986). Longitudinal data analysis using generalized
    linear models. Biometrika 73(1), 13–22.
    Zeger, S. L., Liang, K.-Y. and Albert, P. S. (1988). Models for longitudinal data: a
    generalized estimating equation approach. Biometrics 44(4), 1049–1060.
    Wilson, E. B. (1927). Probable inference, the law of succession, and statistical
    inference. Journal of the American Statistical Association 22(158), 209–212.
"""

from __future__ import annotations

import math
import warnings
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import numpy as np
import numpy.typing as npt
import orjson
import pandas as pd
import pyarrow as pa
import statsmodels.api as sm
from scipy import optimize, special, stats
from statsmodels.genmod.cov_struct import Exchangeable, Independence
from statsmodels.genmod.families import Binomial
from statsmodels.stats.proportion import proportion_confint
from statsmodels.tools.numdiff import approx_fprime
from statsmodels.tools.sm_exceptions import (
    ConvergenceWarning,
    IterationLimitWarning,
    PerfectSeparationError,
    PerfectSeparationWarning,
)

from bikesim.errors import InputError
from bikesim.review.export import read_parquet

FloatArray = npt.NDArray[np.float64]
IntArray = npt.NDArray[np.int64]

RESULT_COLUMNS = ("participant", "group", "trial", "outcome", "gaps_judged", "gaps_accepted",
                  "time_to_spare", "start_delay", "collisions")
"""The columns every results frame needs (more are allowed and ignored)."""

ALL_GROUPS = "all"
"""The group of a trial whose ``group`` is missing."""

OUTCOMES = ("cleared", "collision", "timeout", "aborted", "error")
"""The outcomes :func:`by_group_measures` always counts (others found are counted too)."""

ALPHA = 0.05  # 1 − the confidence of every interval
Z = float(stats.norm.ppf(1.0 - ALPHA / 2.0))  # 1.96: two-sided normal quantile
MEASURES = ("time_to_spare", "start_delay")  # [s]
_BAD_FIT = (ConvergenceWarning, IterationLimitWarning, PerfectSeparationWarning)
_ARROW_ERROR: type[Exception] = pa.ArrowException  # the base of pyarrow's errors

NOT_ESTIMABLE = "not estimable"
"""How every table's ``note`` starts when its numbers are NaN because the data cannot
give them (separation, a flat likelihood, a singular Hessian, no variation)."""

SIGNIFICANT_DIGITS = 3
"""Significant digits of every number ``bikesim analyze`` prints (:func:`significant`)."""


def significant(value: float, digits: int = SIGNIFICANT_DIGITS) -> str:
    """``value`` to ``digits`` significant digits, as analyze prints every number.

    Positional (``3.25``, ``4.00``, ``0.0421``, ``1240``) from 1e-4 to 1e6, scientific outside
    (``3.40e+300``), so that no printed number is longer than a few digits whatever the
    data; ``0`` for zero, ``—`` for NaN, ``∞``/``−∞`` for infinities.
    """
    if math.isnan(value):
        return "—"
    if math.isinf(value):
        return "∞" if value > 0 else "−∞"
    if value == 0.0:
        return "0"
    rounded = float(f"{value:.{digits - 1}e}")  # 9.996 → 10.0: the exponent after rounding
    if not 1e-4 <= abs(rounded) < 1e6:
        return f"{value:.{digits - 1}e}"
    decimals = max(digits - 1 - math.floor(math.log10(abs(rounded))), 0)
    return f"{rounded:.{decimals}f}"


def _not_estimable(reason: str) -> str:
    return f"{NOT_ESTIMABLE}: {reason}"


# --- input ------------------------------------------------------------------------------

def check_results(frame: pd.DataFrame, source: str) -> None:
    """Refuse, in one line naming ``source``, a results frame that cannot be analysed.

    It must be a non-empty table with the columns of :data:`RESULT_COLUMNS`, and in every
    trial ``gaps_judged`` [s] (positive, finite) and ``gaps_accepted`` must be lists of the
    same length with at most one accepted gap, the last; a gap is positive, or NaN (or
    +∞) when no vehicle closed it.
    """
    if not isinstance(frame, pd.DataFrame):
        raise InputError("is not a table of trials", file=source)
    if len(frame) == 0:
        raise InputError("holds no trials", file=source)
    missing = [column for column in RESULT_COLUMNS if column not in frame.columns]
    if missing:
        raise InputError(f"lacks the column(s) {', '.join(missing)} "
                         f"(a results table needs {', '.join(RESULT_COLUMNS)})", file=source)
    for column in (*MEASURES, "collisions"):
        try:
            pd.to_numeric(frame[column], errors="raise")
        except (TypeError, ValueError):
            raise InputError("must be numbers", file=source, field=column) from None
    for participant, trial, gaps, flags in zip(frame["participant"], frame["trial"],
                                               frame["gaps_judged"], frame["gaps_accepted"],
                                               strict=True):
        where = f"participant {participant}, trial {trial}"
        for name, value in (("gaps_judged", gaps), ("gaps_accepted", flags)):
            if not isinstance(value, list | tuple | np.ndarray):
                raise InputError(f"{where}: must be a list, not {type(value).__name__}",
                                 file=source, field=name)
        judged, accepted = _gaps(gaps), _flags(flags)
        if len(judged) != len(accepted):
            raise InputError(f"{where}: {len(judged)} gaps judged but {len(accepted)} "
                             "accepted flags", file=source, field="gaps_accepted")
        if not np.all(np.isnan(judged) | (judged > 0.0)):
            raise InputError(f"{where}: every gap must be a positive number of seconds "
                             "(NaN for one no vehicle closed)", file=source, field="gaps_judged")
        if accepted[:-1].any():
            raise InputError(f"{where}: only the last gap judged can be the accepted one",
                             file=source, field="gaps_accepted")


def check_seed(seed: int) -> None:
    """Refuse a ``--seed`` that numpy's generators do not take."""
    if seed < 0:
        raise InputError("must be ≥ 0", field="--seed", value=seed, has_value=True)


def check_covariates(frame: pd.DataFrame, covariates: Sequence[str]) -> None:
    """Refuse a ``--covariate`` that is not a numeric column of ``frame``: a model's term
    must be a number per trial, and a text column would leave every trial out of the fit."""
    for name in covariates:
        if name not in frame.columns:
            raise InputError(f"is not a column of the results ({', '.join(map(str, frame.columns))})",
                             field="--covariate", value=name, has_value=True)
        if not pd.api.types.is_numeric_dtype(frame[name]):
            raise InputError("is not a numeric column: a covariate is a number per trial",
                             field="--covariate", value=name, has_value=True)


def read_results(path: Path) -> pd.DataFrame:
    """Read a results table from the parquet file ``path`` and check it
    (:func:`check_results`); any file that is not one is an :class:`InputError`."""
    try:
        frame = read_parquet(path)
    except (OSError, ValueError, _ARROW_ERROR) as exc:
        reason = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
        raise InputError(f"cannot be read as a parquet results table ({reason})",
                         file=path) from None
    # `bikesim review DIR --parquet` stores lists as JSON text (null for NaN), so that one
    # table holds trials of any shape; a batch's results.parquet stores them as lists.
    for column in ("gaps_judged", "gaps_accepted"):
        if column in frame.columns:
            frame[column] = [_decoded(value) for value in frame[column]]
    check_results(frame, str(path))
    return frame


def _decoded(value: Any) -> Any:
    if not isinstance(value, str):
        return value
    try:
        items = orjson.loads(value)
    except orjson.JSONDecodeError:
        return value  # check_results says what is wrong with it
    return [math.nan if item is None else item for item in items] if isinstance(items, list) else value


def _gaps(value: Any) -> FloatArray:
    return np.asarray(value, dtype=np.float64).reshape(-1)


def _flags(value: Any) -> npt.NDArray[np.bool_]:
    return np.asarray(value, dtype=np.bool_).reshape(-1)


def _require(frame: pd.DataFrame, columns: Sequence[str]) -> None:
    if not isinstance(frame, pd.DataFrame) or len(frame) == 0:
        raise InputError("holds no trials", file="results")
    missing = [column for column in columns if column not in frame.columns]
    if missing:
        raise InputError(f"lacks the column(s) {', '.join(missing)}", file="results")


def group_labels(frame: pd.DataFrame) -> pd.Series[str]:
    """``group`` as strings, :data:`ALL_GROUPS` where it is missing."""
    group = frame["group"].astype(object)
    return group.where(group.notna(), ALL_GROUPS).astype(str)


# --- judgements and the acceptance curve ------------------------------------------------

def judgements(frame: pd.DataFrame, covariates: Sequence[str] = ()) -> pd.DataFrame:
    """One row per judged gap: ``participant``, ``group``, ``trial``, ``gap`` [s] and
    ``accepted`` (1 if the rider took it, else 0), trials and gaps in the frame's order,
    and each column of ``covariates`` as a number (its trial's value; NaN where it is not
    one).

    Open-ended gaps (NaN or +∞: no vehicle closed them) have no size and are left out: an
    accepted one tells nothing about where acceptance rises, and a rejected one only
    ends a trial that ran out of time.
    """
    _require(frame, ("participant", "group", "trial", "gaps_judged", "gaps_accepted"))
    gaps = [_gaps(value) for value in frame["gaps_judged"]]
    flags = [_flags(value) for value in frame["gaps_accepted"]]
    for gap, flag, trial in zip(gaps, flags, frame["trial"], strict=True):
        if len(gap) != len(flag):
            raise InputError(f"trial {trial}: {len(gap)} gaps judged but {len(flag)} accepted "
                             "flags", file="results", field="gaps_accepted")
    rows = np.repeat(np.arange(len(frame)), [len(gap) for gap in gaps])
    gap = np.concatenate([np.empty(0), *gaps])
    sized = np.isfinite(gap)
    return pd.DataFrame({
        "participant": frame["participant"].astype(str).to_numpy()[rows][sized],
        "group": group_labels(frame).to_numpy()[rows][sized],
        "trial": frame["trial"].to_numpy()[rows][sized],
        "gap": gap[sized],
        "accepted": np.concatenate([np.empty(0, np.bool_), *flags]).astype(np.int64)[sized],
        **{name: pd.to_numeric(frame[name], errors="coerce").to_numpy(np.float64)[rows][sized]
           for name in covariates},
    })


def _bin_edges(gaps: FloatArray, bins: float | Sequence[float]) -> FloatArray:
    """Bin edges [s]: ``bins`` itself if a sequence, else edges ``bins`` s apart on multiples
    of ``bins`` covering every gap (bins hold their lower edge: [low, high))."""
    if isinstance(bins, int | float):
        width = float(bins)
        if not (math.isfinite(width) and width > 0.0):
            raise InputError("the bin width must be a positive number of seconds",
                             field="bins", value=bins, has_value=True)
        if len(gaps) == 0:
            return np.array([0.0, width])
        low = math.floor(float(gaps.min()) / width + 1e-9)
        high = math.floor(float(gaps.max()) / width + 1e-9) + 1
        return np.round(np.arange(low, high + 1) * width, 9)
    edges = np.asarray(bins, dtype=np.float64)
    if edges.ndim != 1 or len(edges) < 2 or not np.all(np.diff(edges) > 0.0):
        raise InputError("bin edges must be two or more increasing gaps [s]", field="bins")
    return edges


def _wilson(successes: Any, trials: Any) -> tuple[Any, Any]:
    """95 % Wilson (1927) score interval of a share (scalars or arrays)."""
    low, high = proportion_confint(successes, trials, alpha=ALPHA, method="wilson")
    # The interval holds the share itself; keep it so when rounding puts 1 − 1e-16 above 1.
    share = np.asarray(successes, dtype=np.float64) / np.asarray(trials, dtype=np.float64)
    return np.minimum(low, share), np.maximum(high, share)


def acceptance_curve(frame: pd.DataFrame, bins: float | Sequence[float] = 0.5) -> pd.DataFrame:
    """The share of gaps accepted per group and gap bin, with its 95 % Wilson interval.

    ``bins`` is a bin width [s] (default 0.5 s, edges on its multiples) or a sequence of
    edges [s]; a bin holds gaps in [``gap_low``, ``gap_high``) and empty bins are left out.
    Columns: ``group``, ``gap_low``, ``gap_high``, ``gap_mean`` (mean gap in the bin) [s],
    ``n`` (gaps judged), ``n_accepted``, ``share`` [-], ``ci_low``, ``ci_high`` [-]
    (Wilson 1927 score interval, ``proportion_confint(method="wilson")``).

    Each gap judged counts once, so a rider who rejected a gap and then took a longer one
    in the same trial contributes to both bins; judgements within a participant are not
    independent, so the intervals are somewhat narrow when riders differ.
    """
    table = judgements(frame)
    edges = _bin_edges(table["gap"].to_numpy(np.float64), bins)
    rows: list[dict[str, Any]] = []
    for group, part in table.groupby("group", sort=True):
        gap = part["gap"].to_numpy(np.float64)
        accepted = part["accepted"].to_numpy(np.int64)
        index = np.searchsorted(edges, gap, side="right") - 1
        for i in range(len(edges) - 1):
            inside = index == i
            n = int(inside.sum())
            if n == 0:
                continue
            k = int(accepted[inside].sum())
            low, high = _wilson(k, n)
            rows.append({"group": str(group), "gap_low": float(edges[i]),
                         "gap_high": float(edges[i + 1]), "gap_mean": float(gap[inside].mean()),
                         "n": n, "n_accepted": k, "share": k / n, "ci_low": float(low),
                         "ci_high": float(high)})
    columns = ["group", "gap_low", "gap_high", "gap_mean", "n", "n_accepted", "share", "ci_low",
               "ci_high"]
    return pd.DataFrame(rows, columns=columns)


# --- logistic critical gap (GEE) --------------------------------------------------------

@dataclass(frozen=True)
class _Fit:
    """A GEE fit: coefficients, their robust (sandwich) covariance, the working correlation."""

    params: FloatArray
    cov: FloatArray
    correlation: str


def _fit_gee(accepted: IntArray, exog: FloatArray, clusters: IntArray,
             equal_weights: bool) -> _Fit | None:
    """Logistic GEE (Liang and Zeger 1986) of ``accepted`` on ``exog``, clustered by
    ``clusters``: exchangeable working correlation, or independence when that fails; None
    when neither converges. The covariance is the robust (sandwich) one. With
    ``equal_weights`` each cluster's observations weigh 1/(its size), so that every cluster
    counts the same (cluster-weighted GEE, Williamson, Datta and Satten 2003)."""
    order = np.argsort(clusters, kind="stable")
    y, x, groups = accepted[order], exog[order], clusters[order]
    weights = 1.0 / np.bincount(groups)[groups] if equal_weights else None
    for name, structure in (("exchangeable", Exchangeable), ("independence", Independence)):
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            try:
                model = sm.GEE(y, x, groups=groups, family=Binomial(), cov_struct=structure(),
                               weights=weights)
                result = model.fit(maxiter=100, cov_type="robust")
            except (ValueError, ArithmeticError, np.linalg.LinAlgError, PerfectSeparationError):
                continue
        if result is None or not result.converged or any(
                issubclass(warning.category, _BAD_FIT) for warning in caught):
            continue
        params = np.asarray(result.params, dtype=np.float64)
        cov = np.asarray(result.cov_robust, dtype=np.float64)
        if np.all(np.isfinite(params)) and np.all(np.isfinite(cov)):
            return _Fit(params, cov, name)
    return None


def _why_no_logistic(gap: FloatArray, accepted: IntArray) -> str:
    """Why a logistic slope cannot be estimated from these judgements ("" when it can)."""
    if len(gap) == 0:
        return _not_estimable("no gaps judged")
    if accepted.min() == accepted.max():
        return _not_estimable(("every gap judged was accepted" if accepted[0] else
                               "no gap judged was accepted") + ": no variation to fit")
    if len(np.unique(gap)) < 2:
        return _not_estimable("every gap judged is as long: no variation in gap to fit")
    longest_rejected, shortest_accepted = gap[accepted == 0].max(), gap[accepted == 1].min()
    if longest_rejected <= shortest_accepted:
        # Complete (or, at equality, quasi-complete) separation: the likelihood keeps
        # rising as the slope grows, so the maximum lies at an infinite slope.
        return _not_estimable(
            f"separation: every rejected gap (at most {significant(longest_rejected)} s) is "
            f"no longer than every accepted gap (at least {significant(shortest_accepted)} s), "
            "so the slope is unbounded; the critical gap lies between them")
    return ""


def _positive_definite(matrix: FloatArray) -> bool:
    """Whether a symmetric matrix is numerically positive definite: every eigenvalue above
    1e-10 times the largest (a smaller one is a direction the data do not pin down)."""
    eigenvalues = np.linalg.eigvalsh(0.5 * (matrix + matrix.T))
    return bool(np.all(np.isfinite(eigenvalues)) and eigenvalues[-1] > 0.0
                and eigenvalues[0] > 1e-10 * eigenvalues[-1])


def _critical_gap(beta0: float, beta1: float, cov: FloatArray) -> tuple[float, float]:
    """``t_c = −β0/β1`` [s] and its delta-method standard error from the 2×2 covariance of
    (β0, β1): gradient (−1/β1, β0/β1²)."""
    t_c = -beta0 / beta1
    gradient = np.array([-1.0 / beta1, beta0 / beta1**2])
    return t_c, float(math.sqrt(max(float(gradient @ cov @ gradient), 0.0)))


@dataclass(frozen=True)
class _Logistic:
    group: str
    n_participants: int
    n_judgements: int
    fit: _Fit | None
    note: str


def _logistic(group: str, part: pd.DataFrame, equal_weights: bool) -> _Logistic:
    gap = part["gap"].to_numpy(np.float64)
    accepted = part["accepted"].to_numpy(np.int64)
    participants = int(part["participant"].nunique())
    note = _why_no_logistic(gap, accepted)
    fit = None
    if not note:
        clusters = pd.factorize(part["participant"])[0].astype(np.int64)
        fit = _fit_gee(accepted, np.column_stack([np.ones_like(gap), gap]), clusters,
                       equal_weights)
        if fit is None:
            note = _not_estimable("the GEE fit did not converge")
        elif fit.params[1] <= 0.0:
            note = _not_estimable("acceptance does not rise with the gap (slope ≤ 0)")
        elif not _positive_definite(fit.cov[:2, :2]):
            note = _not_estimable("the covariance of the intercept and slope is singular")
    return _Logistic(group, participants, len(gap), fit, note)


def _by_group(frame: pd.DataFrame, covariates: Sequence[str] = ()) -> list[tuple[str, pd.DataFrame]]:
    """The judgements of each group of ``frame`` (with ``covariates``), in sorted order; a
    group none of whose trials judged a gap has an empty table."""
    table = judgements(frame, covariates)
    return [(str(group), table[table["group"] == group])
            for group in sorted(group_labels(frame).unique())]


def _logistic_fits(frame: pd.DataFrame, equal_weights: bool) -> list[_Logistic]:
    return [_logistic(group, part, equal_weights) for group, part in _by_group(frame)]


def logistic_critical_gap(frame: pd.DataFrame, equal_weights: bool = True) -> pd.DataFrame:
    """The critical gap of each group as the 50 % point of a logistic regression of
    acceptance on gap, fitted by generalized estimating equations (GEE).

    Model: ``logit P(accept) = β0 + β1·gap`` [gap in s, β1 in 1/s], every gap judged one
    observation, the participants the clusters; exchangeable working correlation (or
    independence when that does not converge, named in ``working_correlation``) and robust
    (sandwich) covariance (Liang and Zeger 1986). The critical gap ``t_c = −β0/β1`` [s] is
    where half the gaps are accepted; its 95 % interval is ``t_c ± 1.96·SE`` with the
    delta-method SE from the full 2×2 robust covariance of (β0, β1).

    GEE is the population-averaged counterpart of a random-intercept logistic model (Zeger,
    Liang and Albert 1988): it describes the share of the population that accepts a gap,
    not one rider. With a symmetric random intercept the marginal 50 % point equals the
    median participant's critical gap, which is why ``t_c`` is comparable with the median
    of a log-normal critical-gap population (:func:`troutbeck_critical_gap`).

    A trial ends at the gap taken, so a rider with a long critical gap judges more gaps
    than one with a short one: pooled as they are, the judgements over-represent the
    hesitant riders and put the 50 % point above the median participant's (by 0.05 s at a
    3.0 s median and 0.07 s at 3.6 s for log-normal critical gaps with σ = 0.1, gaps in a
    random order). With ``equal_weights`` (the default) each participant's judgements weigh
    1/(their number), so every participant counts the same (cluster-weighted GEE;
    Williamson, J. M., Datta, S. and Satten, G. A. (2003), Marginal analyses of clustered
    data when cluster size is informative, Biometrics 59(1), 36–42); as each gap of a
    random order is about equally likely to be presented to a given rider, this removes
    most of the bias (to under 0.01 s there). ``equal_weights=False`` fits the unweighted
    GEE.

    Columns: ``group``, ``n_participants``, ``n_judgements``, ``beta0`` [-], ``beta1``
    [1/s], ``t_c``, ``se``, ``ci_low``, ``ci_high`` [s], ``working_correlation`` and
    ``note``: "" or, starting "not estimable: ", why the group's numbers are NaN (no
    variation in the judgements, separation, no convergence, a slope ≤ 0, a singular
    covariance).
    """
    rows: list[dict[str, Any]] = []
    for result in _logistic_fits(frame, equal_weights):
        row: dict[str, Any] = {"group": result.group, "n_participants": result.n_participants,
                               "n_judgements": result.n_judgements, "beta0": math.nan,
                               "beta1": math.nan, "t_c": math.nan, "se": math.nan,
                               "ci_low": math.nan, "ci_high": math.nan,
                               "working_correlation": "", "note": result.note}
        if result.fit is not None:
            beta0, beta1 = float(result.fit.params[0]), float(result.fit.params[1])
            row.update(beta0=beta0, beta1=beta1, working_correlation=result.fit.correlation)
            if not result.note:
                t_c, se = _critical_gap(beta0, beta1, result.fit.cov[:2, :2])
                row.update(t_c=t_c, se=se, ci_low=t_c - Z * se, ci_high=t_c + Z * se)
        rows.append(row)
    return pd.DataFrame(rows, columns=["group", "n_participants", "n_judgements", "beta0",
                                       "beta1", "t_c", "se", "ci_low", "ci_high",
                                       "working_correlation", "note"])


# --- mixed-effects logistic critical gap (GLMM) ------------------------------------------

GLMM_FIXED_PRIOR_SD = 10.0
"""Prior SD of the GLMM's fixed effects (intercept [-], slope [1/s]): weak beside the data."""

GLMM_LOG_SD_PRIOR_SD = 1.0
"""Prior SD of the log of the random intercepts' SD (statsmodels' default ``vcp_p``)."""

GLMM_DRAWS = 20000
"""Draws from the approximate posterior that give each credible interval."""


def _mixed(part: pd.DataFrame, seed: int, covariates: Sequence[str] = ()) -> dict[str, Any]:
    row: dict[str, Any] = {"n_participants": int(part["participant"].nunique()),
                           "n_judgements": len(part), "median": math.nan, "ci_low": math.nan,
                           "ci_high": math.nan, "between_sd": math.nan, "sd_low": math.nan,
                           "sd_high": math.nan, "decision_noise": math.nan, "note": ""}
    part = part.dropna(subset=list(covariates))
    gap = part["gap"].to_numpy(np.float64)
    accepted = part["accepted"].to_numpy(np.int64)
    row["note"] = _why_no_logistic(gap, accepted)
    if not row["note"] and any(part[name].nunique() < 2 for name in covariates):
        row["note"] = _not_estimable("a covariate does not vary within the group")
    if not row["note"] and row["n_participants"] < 2:
        row["note"] = _not_estimable("a spread between participants needs two or more of them")
    if row["note"]:
        return row
    from scipy import sparse
    from statsmodels.genmod.bayes_mixed_glm import BinomialBayesMixedGLM

    # Centring the gap keeps the intercept and slope nearly uncorrelated in the posterior,
    # which the mean-field approximation (independent factors) assumes.
    centre = float(gap.mean())
    codes = pd.factorize(part["participant"])[0]
    # Covariates centred too: β0 is then the log-odds at the group's mean covariates.
    exog = np.column_stack([np.ones_like(gap), gap - centre,
                            *(part[name].to_numpy(np.float64) - part[name].mean()
                              for name in covariates)])
    exog_vc = sparse.csr_matrix((np.ones(len(gap)), (np.arange(len(gap)), codes)),
                                shape=(len(gap), int(codes.max()) + 1))
    model = BinomialBayesMixedGLM(accepted, exog, exog_vc, np.zeros(exog_vc.shape[1], np.int64),
                                  vcp_p=GLMM_LOG_SD_PRIOR_SD, fe_p=GLMM_FIXED_PRIOR_SD)
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        try:
            fit = model.fit_vb(rng=np.random.default_rng(seed))
        except (ValueError, ArithmeticError, np.linalg.LinAlgError):
            fit = None
    if fit is None or not getattr(fit.optim_retvals, "success", False):
        row["note"] = _not_estimable("the variational fit did not converge")
        return row
    mean = np.array([*fit.fe_mean, fit.vcp_mean[0]], dtype=np.float64)
    sd = np.array([*fit.fe_sd, fit.vcp_sd[0]], dtype=np.float64)
    if not (np.all(np.isfinite(mean)) and np.all(np.isfinite(sd))):
        row["note"] = _not_estimable("the variational fit gave no finite posterior")
        return row
    draws = np.random.default_rng(seed).normal(mean, sd, size=(GLMM_DRAWS, len(mean)))
    slope = draws[:, 1]
    if mean[1] <= 0.0 or float(np.mean(slope <= 0.0)) > ALPHA / 2.0:
        row["note"] = _not_estimable("acceptance does not clearly rise with the gap (slope ≤ 0 "
                                     "within the credible interval)")
        return row
    medians = centre - draws[:, 0] / slope
    spreads = np.exp(draws[:, -1]) / slope
    quantiles = (100.0 * ALPHA / 2.0, 100.0 * (1.0 - ALPHA / 2.0))
    row.update(median=centre - float(mean[0] / mean[1]),
               between_sd=float(math.exp(mean[-1]) / mean[1]),
               decision_noise=float(1.0 / mean[1]))
    row["ci_low"], row["ci_high"] = (float(q) for q in np.percentile(medians, quantiles))
    row["sd_low"], row["sd_high"] = (float(q) for q in np.percentile(spreads, quantiles))
    return row


def mixed_critical_gap(frame: pd.DataFrame, seed: int = 0,
                       covariates: Sequence[str] = ()) -> pd.DataFrame:
    """Each group's median critical gap and the spread of critical gaps between its
    participants, from a logistic regression with a random intercept per participant (a
    generalized linear mixed model, GLMM).

    Model, per group (the groups are ``group``, which ``--by`` sets to any column):
    ``logit P(accept) = β0 + u_i + β1·(gap − ḡ) + Σ γ_k·(x_k − x̄_k)`` [gap, ḡ in s, β1 in
    1/s], ḡ the group's mean gap judged, ``u_i ~ N(0, τ²)`` for participant i, ``x_k`` each
    numeric column of ``covariates`` (a trial's lane number, the participant's age…)
    centred on its mean over the group's judgements (``x̄_k``). Participant i takes a gap half the time at
    ``t_i = ḡ − (β0 + u_i)/β1`` at the mean covariates, so the median participant's
    critical gap there is ``ḡ − β0/β1`` [s] and the SD of the critical gaps between
    participants is ``τ/β1`` [s] (a covariate's γ_k/β1 [s per unit] is how far it moves a
    critical gap); ``1/β1`` [s] is the decision noise, the logistic scale of one rider's
    choices (:class:`bikesim.riders.critical_gap.GapJudge` draws its choices so). A random
    slope is not fitted: with the ten or so gaps a participant judges it is seldom
    identified.

    The fit is Bayesian: statsmodels' ``BinomialBayesMixedGLM.fit_vb``, a mean-field
    variational approximation to the posterior (independent normal factors for β0, β1, ln τ
    and each u_i; Blei, Kucukelbir and McAuliffe 2017), with weak normal priors
    (SD :data:`GLMM_FIXED_PRIOR_SD` on β0 and β1, :data:`GLMM_LOG_SD_PRIOR_SD` on ln τ).
    ``median`` and ``between_sd`` are computed at the posterior means; ``ci_low``/``ci_high``
    and ``sd_low``/``sd_high`` are 95 % credible intervals: the 2.5 and 97.5 percentiles of
    :data:`GLMM_DRAWS` draws from that approximate posterior (``numpy.random.default_rng(seed)``).
    They are intervals of the approximation, not frequentist confidence intervals; the
    mean-field approximation tends to make them somewhat narrow.

    Columns: ``group``, ``n_participants``, ``n_judgements``, ``median``, ``ci_low``,
    ``ci_high``, ``between_sd``, ``sd_low``, ``sd_high``, ``decision_noise`` [s] and
    ``note`` ("" or, starting "not estimable: ", why the numbers are NaN).

    Breslow, N. E. and Clayton, D. G. (1993). Approximate inference in generalized linear
    mixed models. Journal of the American Statistical Association 88(421), 9–25.
    Blei, D. M., Kucukelbir, A. and McAuliffe, J. D. (2017). Variational inference: a review
    for statisticians. Journal of the American Statistical Association 112(518), 859–877.
    """
    for name in covariates:
        if name not in frame.columns:
            raise InputError(f"is not a column of the results ({', '.join(map(str, frame.columns))})",
                             field="covariate", value=name, has_value=True)
    rows = [{"group": group, **_mixed(part, seed, covariates)}
            for group, part in _by_group(frame, covariates)]
    return pd.DataFrame(rows, columns=["group", "n_participants", "n_judgements", "median",
                                       "ci_low", "ci_high", "between_sd", "sd_low", "sd_high",
                                       "decision_noise", "note"])


# --- Raff's critical gap ----------------------------------------------------------------

def _raff(gap: FloatArray, accepted: IntArray) -> tuple[float, str]:
    """Raff's (1950) critical gap [s]: where the number of accepted gaps shorter than t meets
    the number of rejected gaps longer than t.

    Both counts are evaluated at every distinct gap judged and joined linearly in between;
    their difference ``A(t) − R(t)`` never falls, is ≤ 0 at the shortest gap and ≥ 0 at the
    longest, so it crosses 0 once: at a gap, over a run of gaps (its middle is taken) or
    between two (interpolated).
    """
    taken, rejected = np.sort(gap[accepted == 1]), np.sort(gap[accepted == 0])
    if len(taken) == 0 or len(rejected) == 0:
        return math.nan, _not_estimable("needs both accepted and rejected gaps")
    points = np.unique(gap)
    shorter_accepted = np.searchsorted(taken, points, side="left")
    longer_rejected = len(rejected) - np.searchsorted(rejected, points, side="right")
    difference = (shorter_accepted - longer_rejected).astype(np.float64)
    equal = np.flatnonzero(difference == 0.0)
    if len(equal):
        low, high = float(points[equal[0]]), float(points[equal[-1]])
        # Separated judgements leave the counts equal over the whole stretch between the
        # longest gap rejected and the shortest accepted: say that the middle is a convention.
        note = (f"separation: the counts are equal from {significant(low)} s to "
                f"{significant(high)} s; t_c is the middle" if rejected[-1] < taken[0] else "")
        return 0.5 * (low + high), note
    k = int(np.argmax(difference > 0.0))  # first point past the crossing; k ≥ 1
    below, above = difference[k - 1], difference[k]
    return float(points[k - 1] + (points[k] - points[k - 1]) * -below / (above - below)), ""


def raff_critical_gap(frame: pd.DataFrame) -> pd.DataFrame:
    """Each group's critical gap by Raff's (1950) method.

    ``t_c`` [s] is the gap t at which the number of accepted gaps shorter than t equals the
    number of rejected gaps longer than t; the two step functions are evaluated at the gaps
    judged and interpolated linearly between them. Every gap judged counts, so a trial's
    several rejections all enter. Columns: ``group``, ``t_c`` [s], ``n_accepted``,
    ``n_rejected`` (gaps) and ``note``: "", why ``t_c`` is NaN (starting "not estimable:
    "), or, when every rejected gap is shorter than every accepted one, the stretch where
    the counts are equal, whose middle ``t_c`` is.

    Raff, M. S. and Hart, J. W. (1950). A volume warrant for urban stop signs. Eno
    Foundation for Highway Traffic Control.
    """
    rows = []
    for group, part in _by_group(frame):
        gap = part["gap"].to_numpy(np.float64)
        accepted = part["accepted"].to_numpy(np.int64)
        t_c, note = _raff(gap, accepted)
        rows.append({"group": group, "t_c": t_c, "n_accepted": int(accepted.sum()),
                     "n_rejected": int(len(accepted) - accepted.sum()), "note": note})
    return pd.DataFrame(rows, columns=["group", "t_c", "n_accepted", "n_rejected", "note"])


# --- Troutbeck's critical gap -----------------------------------------------------------

def _troutbeck_nll(theta: FloatArray, log_a: FloatArray,
                   log_r: FloatArray) -> tuple[float, FloatArray]:
    """−Σ ln(F(a) − F(r)) of a log-normal F with ``theta = (μ, ln σ)``, and its gradient.

    ``log_r`` is −∞ where no gap was rejected (F(0) = 0), ``log_a`` +∞ where the gap
    accepted was open-ended (F(∞) = 1). With ``z = (ln t − μ)/σ``,
    ``∂F/∂μ = −φ(z)/σ`` and ``∂F/∂ln σ = −z·φ(z)``. Differences of upper-tail
    probabilities are used where both gaps are above the median, so that no precision is
    lost there.
    """
    mu, sigma = float(theta[0]), math.exp(float(theta[1]))
    za, zr = (log_a - mu) / sigma, (log_r - mu) / sigma
    p = np.maximum(np.where(zr > 0.0, special.ndtr(-zr) - special.ndtr(-za),
                            special.ndtr(za) - special.ndtr(zr)), 1e-300)
    density_a, density_r = stats.norm.pdf(za), stats.norm.pdf(zr)
    # z·φ(z) → 0 as z → ±∞
    z_density_a = np.where(np.isfinite(za), za, 0.0) * density_a
    z_density_r = np.where(np.isfinite(zr), zr, 0.0) * density_r
    gradient = np.array([np.sum((density_a - density_r) / p) / sigma,
                         np.sum((z_density_a - z_density_r) / p)])
    return -float(np.sum(np.log(p))), gradient


def _troutbeck(trials: pd.DataFrame) -> dict[str, Any]:
    taken: list[float] = []
    largest_rejected: list[float] = []
    inconsistent = not_accepted = 0
    for gaps, flags in zip(trials["gaps_judged"], trials["gaps_accepted"], strict=True):
        gap, accepted = _gaps(gaps), _flags(flags)
        if not accepted.any():
            not_accepted += 1
            continue
        a = float(gap[accepted][-1])
        a = math.inf if math.isnan(a) else a  # open-ended: no vehicle closed it
        sized = gap[~accepted][np.isfinite(gap[~accepted])]
        r = float(sized.max()) if len(sized) else 0.0
        if a <= r:
            inconsistent += 1
            continue
        taken.append(a)
        largest_rejected.append(r)
    row: dict[str, Any] = {"median": math.nan, "mean": math.nan, "mu": math.nan,
                           "sigma": math.nan, "ci_low": math.nan, "ci_high": math.nan,
                           "n_trials": len(taken), "n_dropped_inconsistent": inconsistent,
                           "n_dropped_not_accepted": not_accepted, "note": ""}
    a_, r_ = np.array(taken), np.array(largest_rejected)
    closed = np.isfinite(a_)
    if closed.sum() < 2 or not (r_ > 0.0).any():
        row["note"] = _not_estimable("needs two or more trials with a (closed) accepted gap "
                                     "and some rejected gaps")
        return row
    if r_.max() < a_.min():
        # Every trial's interval (r, a] holds the same stretch of gaps: a distribution
        # inside it gives every trial probability 1, so the likelihood has no maximum,
        # only a supremum as σ → 0, for any median there.
        row["note"] = _not_estimable(
            f"flat likelihood: each trial's longest rejected gap (at most {significant(r_.max())} "
            f"s) is shorter than every accepted gap (at least {significant(a_.min())} s), so any "
            "median between them, with σ → 0, fits every trial")
        return row
    log_a = np.log(a_)  # +∞ for an open-ended gap
    log_r = np.full(len(r_), -np.inf)
    log_r[r_ > 0.0] = np.log(r_[r_ > 0.0])
    start = np.array([log_a[closed].mean(),
                      math.log(max(float(log_a[closed].std(ddof=1)), 0.02))])

    def nll(theta: FloatArray) -> tuple[float, FloatArray]:
        return _troutbeck_nll(theta, log_a, log_r)

    found = optimize.minimize(nll, start, jac=True, method="BFGS")
    theta = np.asarray(found.x, dtype=np.float64)
    mu, sigma = float(theta[0]), math.exp(float(theta[1]))
    if not (found.success and math.isfinite(mu) and 1e-6 < sigma < 10.0):
        row["note"] = _not_estimable(f"the likelihood maximisation failed ({found.message})")
        return row
    row.update(median=math.exp(mu), mean=math.exp(mu + 0.5 * sigma**2), mu=mu, sigma=sigma)
    # Var(μ̂) from the inverse observed information. At the maximum it does not depend on
    # whether σ or ln σ is the second parameter, so the (μ, ln σ) Hessian serves.
    # The Hessian as the Jacobian of the analytic gradient, by central differences.
    jacobian = approx_fprime(theta, lambda x: nll(x)[1], epsilon=np.array([1e-4 * sigma, 1e-4]),
                             centered=True)
    hessian = 0.5 * (jacobian + jacobian.T)
    if not _positive_definite(hessian):
        row["note"] = _not_estimable("singular Hessian: the likelihood is flat in some "
                                     "direction at its maximum, so no interval for the median")
        return row
    se = math.sqrt(float(np.linalg.inv(hessian)[0, 0]))
    row.update(ci_low=math.exp(mu - Z * se), ci_high=math.exp(mu + Z * se))
    return row


def troutbeck_critical_gap(frame: pd.DataFrame) -> pd.DataFrame:
    """Each group's critical-gap distribution by Troutbeck's (1992) maximum-likelihood method.

    Per trial, ``a`` is the gap accepted and ``r`` the largest gap rejected before it (0 when
    none was, with F(0) = 0; open-ended gaps count as ∞ when accepted and are ignored when
    rejected); a rider's critical gap lies between them. With log-normal
    critical gaps, ``F(t) = Φ((ln t − μ)/σ)``, the method maximises ``Σ ln(F(a_i) − F(r_i))``
    over (μ, σ) (``scipy.optimize.minimize``, BFGS over (μ, ln σ) with the analytic
    gradient, started at the mean and SD of the accepted gaps' logarithms). Trials without
    an accepted gap are dropped (``n_dropped_not_accepted``), as are trials with ``a ≤ r``
    (a longer gap rejected before a shorter one was taken, which noisy decisions allow;
    ``n_dropped_inconsistent``).

    The 95 % interval of the median ``exp(μ)`` is ``exp(μ ± 1.96·SE(μ))``, SE(μ) from the
    inverse of the Hessian of the log-likelihood (central differences of its gradient,
    ``statsmodels.tools.numdiff.approx_fprime``).
    The likelihood takes every trial as independent, so with several trials per
    participant the interval is narrower than the participants warrant.

    Columns: ``group``, ``median``, ``mean`` (``exp(μ + σ²/2)``) [s], ``mu`` [ln s],
    ``sigma`` [-, of ln t], ``ci_low``, ``ci_high`` [s, of the median], ``n_trials`` (used),
    ``n_dropped_inconsistent``, ``n_dropped_not_accepted`` and ``note`` ("" or, starting
    "not estimable: ", why numbers are NaN: too few trials; a flat likelihood, when every
    largest rejected gap is shorter than every accepted one; a failed maximisation; a
    singular Hessian, which leaves the median without an interval).

    Troutbeck, R. J. (1992). Estimating the critical acceptance gap from traffic movements.
    Physical Infrastructure Centre, QUT, Research Report 92-5.
    """
    _require(frame, ("group", "gaps_judged", "gaps_accepted"))
    labels = group_labels(frame)
    rows = [{"group": str(group), **_troutbeck(frame[labels == group])}
            for group in sorted(labels.unique())]
    return pd.DataFrame(rows, columns=["group", "median", "mean", "mu", "sigma", "ci_low",
                                       "ci_high", "n_trials", "n_dropped_inconsistent",
                                       "n_dropped_not_accepted", "note"])


# --- per-group trial measures -----------------------------------------------------------

def _mean_interval(values: FloatArray) -> dict[str, float]:
    """n, mean, SD (n − 1) and the 95 % t interval of the mean of the finite ``values``."""
    values = values[np.isfinite(values)]
    n = len(values)
    mean = float(values.mean()) if n else math.nan
    sd = float(values.std(ddof=1)) if n > 1 else math.nan
    half = float(stats.t.ppf(1.0 - ALPHA / 2.0, n - 1)) * sd / math.sqrt(n) if n > 1 else math.nan
    return {"n": n, "mean": mean, "sd": sd, "ci_low": mean - half, "ci_high": mean + half}


def by_group_measures(frame: pd.DataFrame) -> pd.DataFrame:
    """Per group: the trial measures ``time_to_spare`` and ``start_delay`` [s], the collision
    rate and the number of trials per outcome.

    For each measure, over the trials where it is not NaN: ``<measure>_n``, ``_mean``,
    ``_sd`` (n − 1 denominator) and ``_ci_low``/``_ci_high``, the 95 % interval of the mean
    ``mean ± t(0.975, n − 1)·SD/√n`` (``scipy.stats.t``). Trials count as independent here;
    when participants differ, a participant's trials are alike and the interval is narrower
    than the participants warrant.

    Then ``n_trials``, ``n_participants``, ``collision_trials`` (trials with
    ``collisions > 0``), ``collision_rate`` [-] with its 95 % Wilson interval
    ``collision_ci_low``/``collision_ci_high``, and ``outcome_<name>``: trials per outcome,
    for each of :data:`OUTCOMES` and any other outcome in the frame.
    """
    _require(frame, ("participant", "group", "outcome", *MEASURES, "collisions"))
    labels = group_labels(frame)
    outcomes = [*OUTCOMES, *sorted(set(frame["outcome"].astype(str)) - set(OUTCOMES))]
    rows = []
    for group in sorted(labels.unique()):
        part = frame[labels == group]
        row: dict[str, Any] = {"group": str(group), "n_trials": len(part),
                               "n_participants": int(part["participant"].nunique())}
        for measure in MEASURES:
            values = pd.to_numeric(part[measure], errors="coerce").to_numpy(np.float64)
            row.update({f"{measure}_{key}": value
                        for key, value in _mean_interval(values).items()})
        collided = int((pd.to_numeric(part["collisions"], errors="coerce").fillna(0) > 0).sum())
        low, high = _wilson(collided, len(part))
        row.update(collision_trials=collided, collision_rate=collided / len(part),
                   collision_ci_low=float(low), collision_ci_high=float(high))
        counts = part["outcome"].astype(str).value_counts()
        row.update({f"outcome_{name}": int(counts.get(name, 0)) for name in outcomes})
        rows.append(row)
    return pd.DataFrame(rows)


# --- waiting at the kerb: time-to-event models -------------------------------------------

WAITING_COLUMNS = ("start_moving", "duration")
"""The columns the waiting-time models need besides :data:`RESULT_COLUMNS`: when the bicycle
started moving and how long the trial ran [s] (``bikesim review --parquet`` and a batch's
results have both)."""


def waiting_times(frame: pd.DataFrame) -> pd.DataFrame:
    """One row per trial: how long the rider waited at the kerb, and whether the wait ended
    in a start (an event) or was cut off (right-censored).

    ``waiting`` [s] is ``start_moving``, the time from the trial start at which the bicycle
    started moving, with ``crossed`` = 1; a trial in which it never started (a timeout, an
    abort, an error) waited at least its ``duration`` and enters censored there
    (``crossed`` = 0), never dropped. A trial with neither time cannot enter and is left out.
    Columns: ``participant``, ``group``, ``trial``, ``outcome``, ``waiting`` [s], ``crossed``.
    """
    _require(frame, ("participant", "group", "trial", "outcome", *WAITING_COLUMNS))
    start = pd.to_numeric(frame["start_moving"], errors="coerce").to_numpy(np.float64)
    duration = pd.to_numeric(frame["duration"], errors="coerce").to_numpy(np.float64)
    crossed = np.isfinite(start)
    waiting = np.where(crossed, start, duration)
    usable = _usable_waits(frame)
    return pd.DataFrame({
        "participant": frame["participant"].astype(str).to_numpy()[usable],
        "group": group_labels(frame).to_numpy()[usable],
        "trial": frame["trial"].to_numpy()[usable],
        "outcome": frame["outcome"].astype(str).to_numpy()[usable],
        "waiting": waiting[usable],
        "crossed": crossed[usable].astype(np.int64),
    })


def kaplan_meier_fitter(waiting: pd.DataFrame) -> Any:
    """The fitted ``lifelines.KaplanMeierFitter`` (95 % band) of rows of :func:`waiting_times`."""
    from lifelines import KaplanMeierFitter

    fitter = KaplanMeierFitter(alpha=ALPHA)
    fitter.fit(waiting["waiting"].to_numpy(np.float64), waiting["crossed"].to_numpy(np.int64))
    return fitter


def kaplan_meier_waiting(frame: pd.DataFrame) -> pd.DataFrame:
    """Each group's Kaplan–Meier (1958) median wait at the kerb [s], with its 95 % interval.

    The product-limit estimate ``S(t) = Π_{t_j ≤ t} (1 − d_j/n_j)`` of the share still
    waiting at t, from :func:`waiting_times` (timeouts and aborts right-censored), by
    ``lifelines.KaplanMeierFitter``; its pointwise 95 % band is the exponential Greenwood
    (log(−log S)) interval, and the median's interval is where that band's ends fall to 0.5
    (Brookmeyer and Crowley 1982). The median is the first time at which S falls to 0.5
    or below, found here rather than by lifelines, whose S, a product computed through
    logarithms, can stay a rounding error above 0.5 where it is exactly 0.5. A median (or
    an end of its interval) that the curve never reaches, because too many trials are
    censored, is +∞ and said so in ``note``.

    Columns: ``group``, ``n_trials``, ``n_crossed``, ``n_censored``, ``median``, ``ci_low``,
    ``ci_high`` [s], ``note``.

    Kaplan, E. L. and Meier, P. (1958). Nonparametric estimation from incomplete
    observations. Journal of the American Statistical Association 53(282), 457–481.
    Brookmeyer, R. and Crowley, J. (1982). A confidence interval for the median survival
    time. Biometrics 38(1), 29–41.
    """
    table = waiting_times(frame)
    rows = []
    for group in sorted(group_labels(frame).unique()):
        part = table[table["group"] == group]
        row: dict[str, Any] = {"group": str(group), "n_trials": len(part),
                               "n_crossed": int(part["crossed"].sum()),
                               "n_censored": int(len(part) - part["crossed"].sum()),
                               "median": math.nan, "ci_low": math.nan, "ci_high": math.nan,
                               "note": ""}
        if row["n_crossed"] == 0:
            row["note"] = _not_estimable("no trial of the group ended in a start")
            rows.append(row)
            continue
        fitter = kaplan_meier_fitter(part)
        band = fitter.confidence_interval_
        row.update(median=_half_reached(fitter.survival_function_.iloc[:, 0]),
                   ci_low=_half_reached(band.iloc[:, 0]), ci_high=_half_reached(band.iloc[:, 1]))
        if math.isinf(row["median"]) or math.isinf(row["ci_high"]):
            row["note"] = ("too many waits censored: the curve does not fall to 0.5"
                           if math.isinf(row["median"]) else
                           "too many waits censored: the band does not fall to 0.5")
        rows.append(row)
    return pd.DataFrame(rows, columns=["group", "n_trials", "n_crossed", "n_censored", "median",
                                       "ci_low", "ci_high", "note"])


def _half_reached(curve: pd.Series[float]) -> float:
    """s; the first time of a step curve (indexed by time) at which it is at most 0.5, up to
    a rounding error of 1e-9; +∞ when it never falls so far."""
    reached = curve.to_numpy(np.float64) <= 0.5 + 1e-9
    return float(curve.index[int(np.argmax(reached))]) if reached.any() else math.inf


def logrank_waiting(frame: pd.DataFrame) -> dict[str, Any]:
    """The log-rank test (Mantel 1966) that every group's waiting-time distribution is the
    same: ``{"statistic", "df", "p", "note"}`` (``lifelines.statistics.
    multivariate_logrank_test``, χ² with groups − 1 degrees of freedom; timeouts and aborts
    right-censored). NaN with a note when there is one group or no start.

    Mantel, N. (1966). Evaluation of survival data and two new rank order statistics arising
    in its consideration. Cancer Chemotherapy Reports 50(3), 163–170.
    """
    from lifelines.statistics import multivariate_logrank_test

    table = waiting_times(frame)
    groups = sorted(table["group"].unique())
    result: dict[str, Any] = {"statistic": math.nan, "df": len(groups) - 1, "p": math.nan,
                              "note": ""}
    if len(groups) < 2:
        result["note"] = _not_estimable("the log-rank test compares two or more groups")
    elif table["crossed"].sum() == 0:
        result["note"] = _not_estimable("no trial ended in a start")
    else:
        test = multivariate_logrank_test(table["waiting"], table["group"], table["crossed"])
        result.update(statistic=float(test.test_statistic), p=float(test.p_value))
    return result


def cox_waiting(frame: pd.DataFrame, covariates: Sequence[str] = ()) -> pd.DataFrame:
    """A Cox (1972) proportional-hazards model of the wait at the kerb, and its check.

    The hazard of starting at t is ``h0(t)·exp(Σ β_k x_k)``: ``x`` is an indicator of each
    group but the first (sorted; covariate ``group[<name>]``, its hazard ratio against the
    first group) and each numeric column of ``covariates`` (per unit of it). Timeouts and
    aborts enter right-censored (:func:`waiting_times`). Fitted by ``lifelines.CoxPHFitter``
    (Efron's ties) with the participants as clusters (robust sandwich covariance, as a
    participant's trials are alike); a hazard ratio above 1 means starting sooner.

    The proportional-hazards assumption is checked per covariate by the test of Grambsch
    and Therneau (1994) on the scaled Schoenfeld residuals against the rank of time
    (``lifelines.statistics.proportional_hazard_test``): ``ph_p`` below 0.05 says the
    covariate's effect changes with time, so its hazard ratio is an average.

    Columns: ``covariate``, ``hazard_ratio``, ``ci_low``, ``ci_high`` (95 %), ``p`` (Wald),
    ``ph_p`` and ``note``; a model that cannot be fitted gives one row, covariate ``""``,
    with the reason in ``note``.

    Cox, D. R. (1972). Regression models and life-tables. Journal of the Royal Statistical
    Society B 34(2), 187–220.
    Grambsch, P. M. and Therneau, T. M. (1994). Proportional hazards tests and diagnostics
    based on weighted residuals. Biometrika 81(3), 515–526.
    """
    from lifelines import CoxPHFitter
    from lifelines.exceptions import ConvergenceError
    from lifelines.statistics import proportional_hazard_test

    columns = ["covariate", "hazard_ratio", "ci_low", "ci_high", "p", "ph_p", "note"]
    for name in covariates:
        if name not in frame.columns:
            raise InputError(f"is not a column of the results ({', '.join(map(str, frame.columns))})",
                             field="covariate", value=name, has_value=True)
    table = waiting_times(frame)
    kept = frame[_usable_waits(frame)]  # the rows of `table`, in its order
    data = pd.DataFrame({"waiting": table["waiting"].to_numpy(np.float64),
                         "crossed": table["crossed"].to_numpy(np.int64),
                         "participant": table["participant"].to_numpy()})
    groups = sorted(table["group"].unique())
    for group in groups[1:]:
        data[f"group[{group}]"] = (table["group"].to_numpy() == group).astype(np.float64)
    for name in covariates:
        data[name] = pd.to_numeric(kept[name], errors="coerce").to_numpy(np.float64)
    data = data.dropna()
    names = [c for c in data.columns if c not in ("waiting", "crossed", "participant")]

    def failed(reason: str) -> pd.DataFrame:
        return pd.DataFrame([{"covariate": "", "hazard_ratio": math.nan, "ci_low": math.nan,
                              "ci_high": math.nan, "p": math.nan, "ph_p": math.nan,
                              "note": _not_estimable(reason)}], columns=columns)

    if not names:
        return failed("no covariate: one group and no other covariate given")
    if data["crossed"].sum() < len(names) + 1:
        return failed("too few trials ended in a start")
    if any(data[name].nunique() < 2 for name in names):
        return failed("a covariate does not vary")
    fitter = CoxPHFitter(alpha=ALPHA)
    with warnings.catch_warnings(record=True):
        warnings.simplefilter("always")
        try:
            fitter.fit(data, duration_col="waiting", event_col="crossed",
                       cluster_col="participant")
            check = proportional_hazard_test(fitter, data,
                                             time_transform="rank")
        except (ConvergenceError, ValueError, ArithmeticError, np.linalg.LinAlgError) as exc:
            reason = (str(exc).strip().splitlines() or [type(exc).__name__])[0]
            return failed(f"the Cox fit failed ({reason})")
    summary = fitter.summary
    ph = check.summary["p"]
    rows = [{"covariate": name, "hazard_ratio": float(summary.loc[name, "exp(coef)"]),
             "ci_low": float(summary.loc[name, "exp(coef) lower 95%"]),
             "ci_high": float(summary.loc[name, "exp(coef) upper 95%"]),
             "p": float(summary.loc[name, "p"]), "ph_p": float(ph.loc[name]), "note": ""}
            for name in names]
    return pd.DataFrame(rows, columns=columns)


def _usable_waits(frame: pd.DataFrame) -> npt.NDArray[np.bool_]:
    """Which trials have a wait: a start, or else a duration to censor it at."""
    start = pd.to_numeric(frame["start_moving"], errors="coerce").to_numpy(np.float64)
    duration = pd.to_numeric(frame["duration"], errors="coerce").to_numpy(np.float64)
    waiting = np.where(np.isfinite(start), start, duration)
    return np.asarray(np.isfinite(waiting) & (waiting >= 0.0))


# --- Plumert's measures against the gap taken -------------------------------------------

TIGHT_FIT = 1.0
"""s; a crossing with less time to spare than this is a tight fit (Plumert, Kearney and
Cremer 2004 count the crossings that left under a second)."""


def accepted_gaps(frame: pd.DataFrame) -> FloatArray:
    """s; each trial's accepted gap: the last gap judged when it was taken and has a size,
    else NaN (none taken, or an open road)."""
    _require(frame, ("gaps_judged", "gaps_accepted"))
    taken = []
    for gaps, flags in zip(frame["gaps_judged"], frame["gaps_accepted"], strict=True):
        gap, accepted = _gaps(gaps), _flags(flags)
        taken.append(float(gap[-1]) if len(gap) and accepted[-1] else math.nan)
    return np.asarray(taken, dtype=np.float64)


def measures_by_gap(frame: pd.DataFrame) -> pd.DataFrame:
    """Time to spare and start delay [s] against the accepted gap [s]: a straight line per
    group and measure, ``measure = a + b·gap``, by least squares over the trials with both
    (``statsmodels.OLS``), with the participants as clusters (cluster-robust covariance,
    as a participant's trials are alike). Plumert, Kearney and Cremer (2004) read the
    children's smaller time to spare, at the same gaps, from such lines.

    Columns: ``group``, ``measure``, ``n_trials``, ``n_participants``, ``intercept`` [s],
    ``slope`` [s/s], ``slope_low``, ``slope_high`` (95 %), ``note``.

    Plumert, J. M., Kearney, J. K. and Cremer, J. F. (2004). Children's perception of gap
    affordances: bicycling across traffic-filled intersections in an immersive virtual
    environment. Child Development 75(4), 1243–1253.
    """
    _require(frame, ("participant", "group", *MEASURES))
    gap = accepted_gaps(frame)
    labels = group_labels(frame).to_numpy()
    participants = frame["participant"].astype(str).to_numpy()
    rows = []
    for group in sorted(set(labels)):
        for measure in MEASURES:
            values = pd.to_numeric(frame[measure], errors="coerce").to_numpy(np.float64)
            use = (labels == group) & np.isfinite(gap) & np.isfinite(values)
            row: dict[str, Any] = {"group": str(group), "measure": measure,
                                   "n_trials": int(use.sum()),
                                   "n_participants": len(set(participants[use])),
                                   "intercept": math.nan, "slope": math.nan,
                                   "slope_low": math.nan, "slope_high": math.nan, "note": ""}
            if row["n_participants"] < 2 or len(np.unique(gap[use])) < 2:
                row["note"] = _not_estimable("a line needs two or more participants and two or "
                                             "more accepted gap sizes")
            else:
                clusters = pd.factorize(participants[use])[0]
                fit = sm.OLS(values[use], sm.add_constant(gap[use])).fit(
                    cov_type="cluster", cov_kwds={"groups": clusters})
                low, high = np.asarray(fit.conf_int(alpha=ALPHA))[1]
                row.update(intercept=float(fit.params[0]), slope=float(fit.params[1]),
                           slope_low=float(low), slope_high=float(high))
            rows.append(row)
    return pd.DataFrame(rows, columns=["group", "measure", "n_trials", "n_participants",
                                       "intercept", "slope", "slope_low", "slope_high", "note"])


def tight_fits(frame: pd.DataFrame, threshold: float = TIGHT_FIT) -> pd.DataFrame:
    """Per group, the share of crossings with a time to spare below ``threshold`` [s]
    (default :data:`TIGHT_FIT`), of the trials that have one, with its 95 % Wilson (1927)
    interval. Columns: ``group``, ``threshold`` [s], ``n_trials``, ``n_tight``, ``share``,
    ``ci_low``, ``ci_high`` [-], ``note``."""
    _require(frame, ("group", "time_to_spare"))
    if not (math.isfinite(threshold) and threshold > 0.0):
        raise InputError("must be a positive number of seconds", field="threshold",
                         value=threshold, has_value=True)
    labels = group_labels(frame)
    spare = pd.to_numeric(frame["time_to_spare"], errors="coerce").to_numpy(np.float64)
    rows = []
    for group in sorted(labels.unique()):
        values = spare[(labels == group).to_numpy() & np.isfinite(spare)]
        n, k = len(values), int((values < threshold).sum())
        row: dict[str, Any] = {"group": str(group), "threshold": threshold, "n_trials": n,
                               "n_tight": k, "share": math.nan, "ci_low": math.nan,
                               "ci_high": math.nan, "note": ""}
        if n == 0:
            row["note"] = _not_estimable("no trial of the group has a time to spare")
        else:
            low, high = _wilson(k, n)
            row.update(share=k / n, ci_low=float(low), ci_high=float(high))
        rows.append(row)
    return pd.DataFrame(rows, columns=["group", "threshold", "n_trials", "n_tight", "share",
                                       "ci_low", "ci_high", "note"])


# --- design power -----------------------------------------------------------------------

def _difference_test(fit: _Fit) -> float:
    """Two-sided p of the Wald test that the two groups' critical gaps are equal, from the
    model ``logit P = β0 + β1·gap + β2·b + β3·gap·b`` (b = 1 in the second group):
    ``t_a = −β0/β1``, ``t_b = −(β0+β2)/(β1+β3)``, the difference's SE by the delta method
    from the full 4×4 robust covariance."""
    b0, b1, b2, b3 = (float(value) for value in fit.params)
    c0, c1 = b0 + b2, b1 + b3
    if b1 <= 0.0 or c1 <= 0.0:
        return math.nan
    difference = -c0 / c1 + b0 / b1
    d_b = np.array([-1.0 / c1, c0 / c1**2, -1.0 / c1, c0 / c1**2])  # ∂t_b/∂β
    d_a = np.array([-1.0 / b1, b0 / b1**2, 0.0, 0.0])  # ∂t_a/∂β
    gradient = d_b - d_a
    variance = float(gradient @ fit.cov @ gradient)
    if not variance > 0.0:
        return math.nan
    return float(2.0 * stats.norm.sf(abs(difference) / math.sqrt(variance)))


def power_by_resampling(frame: pd.DataFrame, counts: Sequence[int], replicates: int, seed: int,
                        alpha: float = 0.05, equal_weights: bool = True) -> pd.DataFrame:
    """The power to tell the two groups' critical gaps apart with ``n`` participants per
    group, estimated by resampling a pilot batch (a design-power helper: the pilot's
    participants stand for the population, so the answer is only as good as the pilot).

    For each ``n`` in ``counts``, ``replicates`` times: draw ``n`` participants per group
    with replacement (each draw brings all of that participant's trials and is its own
    cluster; ``numpy.random.default_rng(seed)``), fit one logistic GEE on both groups with
    gap, a group indicator and their interaction (as :func:`logistic_critical_gap`:
    participants as clusters, exchangeable or else independence working correlation, robust
    covariance, ``equal_weights`` per drawn participant), and Wald-test the difference of
    the two critical gaps ``t_c = −β0/β1`` (delta method) at ``alpha``. The groups are
    resampled independently, which suits a between-participants design.

    Columns: ``n_participants`` (per group), ``replicates``, ``n_failed`` (resamples whose
    fit did not converge or gave a slope ≤ 0; they count as not detected), ``n_detected``,
    ``detected_share`` [-] and its 95 % Wilson interval ``ci_low``/``ci_high``.
    """
    _require(frame, ("participant", "group", "gaps_judged", "gaps_accepted"))
    table = judgements(frame)
    groups = sorted(table["group"].unique())
    if len(groups) != 2:
        raise InputError(f"the power of a difference needs exactly two groups, not {len(groups)} "
                         f"({', '.join(map(str, groups))})", file="results", field="group")
    if replicates < 1:
        raise InputError("must be at least 1", field="replicates", value=replicates,
                         has_value=True)
    if not 0.0 < alpha < 1.0:
        raise InputError("must lie between 0 and 1", field="alpha", value=alpha, has_value=True)
    if any(int(n) < 2 for n in counts):
        raise InputError("every participant count must be at least 2", field="counts",
                         value=list(counts), has_value=True)
    pools: list[list[tuple[FloatArray, IntArray]]] = []
    for group in groups:
        part = table[table["group"] == group]
        pools.append([(rows["gap"].to_numpy(np.float64), rows["accepted"].to_numpy(np.int64))
                      for _, rows in part.groupby("participant", sort=True)])
    rng = np.random.default_rng(seed)
    result = []
    for n in (int(count) for count in counts):
        detected = failed = 0
        for _ in range(replicates):
            gaps: list[FloatArray] = []
            flags: list[IntArray] = []
            indicators: list[FloatArray] = []
            clusters: list[IntArray] = []
            for b, pool in enumerate(pools):
                for k, draw in enumerate(rng.integers(0, len(pool), size=n)):
                    gap, accepted = pool[int(draw)]
                    gaps.append(gap)
                    flags.append(accepted)
                    indicators.append(np.full(len(gap), float(b)))
                    clusters.append(np.full(len(gap), b * n + k, dtype=np.int64))
            gap_all, indicator = np.concatenate(gaps), np.concatenate(indicators)
            exog = np.column_stack([np.ones_like(gap_all), gap_all, indicator, gap_all * indicator])
            fit = _fit_gee(np.concatenate(flags), exog, np.concatenate(clusters), equal_weights)
            p = math.nan if fit is None else _difference_test(fit)
            if math.isnan(p):
                failed += 1
            elif p < alpha:
                detected += 1
        low, high = _wilson(detected, replicates)
        result.append({"n_participants": n, "replicates": replicates, "n_failed": failed,
                       "n_detected": detected, "detected_share": detected / replicates,
                       "ci_low": float(low), "ci_high": float(high)})
    return pd.DataFrame(result, columns=["n_participants", "replicates", "n_failed", "n_detected",
                                         "detected_share", "ci_low", "ci_high"])


# --- every estimate, machine-readably ----------------------------------------------------

def _number(value: Any) -> float | None:
    """A JSON number: None for NaN (JSON has none), the value otherwise (±∞ as ±1e308 would
    lie, so an infinite bound is None too and its note says why)."""
    number = float(value)
    return number if math.isfinite(number) else None


def _interval(estimate: Any, low: Any, high: Any, name: str = "estimate") -> dict[str, float | None]:
    return {name: _number(estimate), "low": _number(low), "high": _number(high)}


def estimates(frame: pd.DataFrame, seed: int = 0, covariates: Sequence[str] = (),
              mixed: pd.DataFrame | None = None) -> dict[str, Any]:
    """Every estimate of the analysis under stable keys (what ``bikesim analyze --json``
    writes; every interval 95 %, every time in s, NaN and ±∞ as null):

    - ``critical_gap.<method>.<group>.{estimate, low, high}`` for ``glmm``
      (:func:`mixed_critical_gap`, credible interval), ``gee``
      (:func:`logistic_critical_gap`), ``raff`` (:func:`raff_critical_gap`; no interval,
      low and high null) and ``troutbeck`` (:func:`troutbeck_critical_gap`, the median);
    - ``between_participant_sd.<group>.{estimate, low, high}`` (GLMM, credible interval);
    - ``waiting.km_median.<group>.{estimate, low, high}`` (:func:`kaplan_meier_waiting`),
      ``waiting.logrank_p`` (:func:`logrank_waiting`) and
      ``waiting.cox.<covariate>.{hazard_ratio, low, high}`` (:func:`cox_waiting`);
    - ``time_to_spare.<group>.{mean, low, high}`` (:func:`by_group_measures`);
    - ``tight_fits.<group>.{share, low, high}`` (:func:`tight_fits`, below 1 s) and
      ``collisions.<group>.{rate, low, high}`` (trials with a collision, Wilson interval);
    - ``not_estimable``: ``{key: reason}`` for every estimate above that is null, and why.

    A results table without ``start_moving`` and ``duration`` has no ``waiting`` numbers;
    ``not_estimable["waiting"]`` says so. ``mixed``, when given, is
    ``mixed_critical_gap(frame, seed, covariates)`` computed already (the slowest of the
    fits).
    """
    notes: dict[str, str] = {}

    def by_group(table: pd.DataFrame, key: str, columns: tuple[str, str, str],
                 name: str = "estimate") -> dict[str, Any]:
        values: dict[str, Any] = {}
        for row in table.to_dict("records"):
            group = str(row["group"])
            estimate, low, high = (row.get(column, math.nan) for column in columns)
            values[group] = _interval(estimate, low, high, name=name)
            note = str(row.get("note") or "")
            if note.startswith(NOT_ESTIMABLE) or values[group][name] is None:
                notes[f"{key}.{group}"] = note or _not_estimable("no trials with the measure")
        return values

    if mixed is None:
        mixed = mixed_critical_gap(frame, seed, covariates)
    result: dict[str, Any] = {"critical_gap": {
        "glmm": by_group(mixed, "critical_gap.glmm", ("median", "ci_low", "ci_high")),
        "gee": by_group(logistic_critical_gap(frame), "critical_gap.gee",
                        ("t_c", "ci_low", "ci_high")),
        "raff": by_group(raff_critical_gap(frame), "critical_gap.raff",
                         ("t_c", "no interval", "no interval")),
        "troutbeck": by_group(troutbeck_critical_gap(frame), "critical_gap.troutbeck",
                              ("median", "ci_low", "ci_high")),
    }}
    result["between_participant_sd"] = by_group(mixed, "between_participant_sd",
                                                ("between_sd", "sd_low", "sd_high"))
    missing = [column for column in WAITING_COLUMNS if column not in frame.columns]
    if missing:
        notes["waiting"] = _not_estimable(f"the results lack the column(s) {', '.join(missing)}")
        result["waiting"] = {"km_median": {}, "logrank_p": None, "cox": {}}
    else:
        logrank = logrank_waiting(frame)
        if logrank["note"]:
            notes["waiting.logrank_p"] = logrank["note"]
        cox: dict[str, Any] = {}
        for row in cox_waiting(frame, covariates).to_dict("records"):
            if row["note"]:
                notes["waiting.cox"] = row["note"]
                continue
            cox[row["covariate"]] = _interval(row["hazard_ratio"], row["ci_low"], row["ci_high"],
                                              name="hazard_ratio")
        result["waiting"] = {
            "km_median": by_group(kaplan_meier_waiting(frame), "waiting.km_median",
                                  ("median", "ci_low", "ci_high")),
            "logrank_p": _number(logrank["p"]), "cox": cox}
    measures = by_group_measures(frame)
    result["time_to_spare"] = by_group(measures, "time_to_spare",
                                       ("time_to_spare_mean", "time_to_spare_ci_low",
                                        "time_to_spare_ci_high"), name="mean")
    result["tight_fits"] = by_group(tight_fits(frame), "tight_fits",
                                    ("share", "ci_low", "ci_high"), name="share")
    result["collisions"] = by_group(measures, "collisions",
                                    ("collision_rate", "collision_ci_low", "collision_ci_high"),
                                    name="rate")
    result["not_estimable"] = notes
    return result


# --- plot and report --------------------------------------------------------------------

DODGE = 0.08
"""s: how far apart the groups' points of one gap bin are drawn, so none hides another."""

MARKERS = ("o", "s", "^", "D", "v", "P", "X")


def plot_acceptance(frame: pd.DataFrame, path: Path) -> None:
    """Draw the acceptance curves to ``path`` (PNG, PDF or SVG, by its suffix).

    Per group: the empirical acceptance curve, the binned shares of gaps accepted
    (:func:`acceptance_curve`) joined by a line, with their 95 % Wilson intervals; the
    fitted logistic curve of :func:`logistic_critical_gap` with its 95 % band (delta method
    on the linear predictor, ``expit(η ± 1.96·SE(η))``, ``SE(η)² = x'Σx`` with the robust
    covariance Σ) and its critical gap ``t_c`` marked, or, when the fit is not estimable,
    the reason in the legend. Each group has its own colour and marker, and its points are
    moved :data:`DODGE` s from the other groups' (the bin's mean gap is the middle), so
    that groups with the same shares stay visible.
    """
    # Imported here: matplotlib takes longer to import than the rest of the analysis.
    import matplotlib

    matplotlib.use("Agg")  # files only; a study machine may have no display
    import matplotlib.pyplot as plt

    curve = acceptance_curve(frame)
    fits = {fit.group: fit for fit in _logistic_fits(frame, equal_weights=True)}
    table = judgements(frame)
    grid = np.linspace(float(table["gap"].min()), float(table["gap"].max()), 200)
    figure, axes = plt.subplots(figsize=(8.0, 5.0), layout="constrained")
    groups = sorted(fits)
    for i, group in enumerate(groups):
        colour, marker = f"C{i % 10}", MARKERS[i % len(MARKERS)]
        observed = curve[curve["group"] == group]
        share = observed["share"].to_numpy(np.float64)
        gap = observed["gap_mean"].to_numpy(np.float64) + (i - (len(groups) - 1) / 2) * DODGE
        axes.plot(gap, share, color=colour, linewidth=1.0, alpha=0.6, gid=f"empirical:{group}")
        axes.errorbar(gap, share,
                      yerr=np.maximum(np.vstack([share - observed["ci_low"].to_numpy(np.float64),
                                                 observed["ci_high"].to_numpy(np.float64) - share]),
                                      0.0),
                      fmt=marker, color=colour, alpha=0.8, capsize=3, markersize=5,
                      gid=f"observed:{group}",
                      label=f"{group}: share accepted (95 % Wilson)")
        result = fits[group]
        if result.fit is None or result.note:
            # "not estimable: separation: every gap …": the legend names the first clause.
            reason = result.note.removeprefix(f"{NOT_ESTIMABLE}: ").split(":")[0]
            axes.plot([], [], color=colour, linestyle="none", gid=f"no-fit:{group}",
                      label=f"{group}: logistic fit {NOT_ESTIMABLE} ({reason})")
            continue
        x = np.column_stack([np.ones_like(grid), grid])
        eta = x @ result.fit.params[:2]
        se = np.sqrt(np.maximum(np.einsum("ij,jk,ik->i", x, result.fit.cov[:2, :2], x), 0.0))
        axes.plot(grid, special.expit(eta), color=colour, linewidth=1.5, gid=f"fit:{group}",
                  label=f"{group}: logistic GEE fit")
        axes.fill_between(grid, special.expit(eta - Z * se), special.expit(eta + Z * se),
                          color=colour, alpha=0.2, linewidth=0, label=f"{group}: 95 % band")
        t_c, _ = _critical_gap(float(result.fit.params[0]), float(result.fit.params[1]),
                               result.fit.cov[:2, :2])
        axes.axvline(t_c, color=colour, linestyle="--", linewidth=1.0, gid=f"t_c:{group}")
        axes.annotate(f"$t_c$ = {significant(t_c)} s", (t_c, 0.03 + 0.07 * i), xytext=(4, 0),
                      textcoords="offset points", color=colour, fontsize="small")
    axes.axhline(0.5, color="0.6", linestyle=":", linewidth=0.8)
    axes.set_ylim(-0.02, 1.02)
    axes.set_xlabel("gap [s]")
    axes.set_ylabel("share of gaps accepted [–]")
    axes.grid(True, linewidth=0.3)
    axes.legend(loc="upper left", fontsize="small")
    try:
        figure.savefig(path, dpi=120)
    except (OSError, ValueError) as exc:
        raise InputError(f"cannot write the plot ({exc})", file=path) from None
    finally:
        plt.close(figure)


def analysis_report(frame: pd.DataFrame) -> dict[str, pd.DataFrame]:
    """Every summary table of a results frame, by name: ``acceptance_curve``,
    ``logistic_critical_gap``, ``raff_critical_gap``, ``troutbeck_critical_gap`` and
    ``by_group_measures`` (see each function). The long :func:`judgements` table and the
    resampling power (:func:`power_by_resampling`) are not included."""
    return {
        "acceptance_curve": acceptance_curve(frame),
        "logistic_critical_gap": logistic_critical_gap(frame),
        "raff_critical_gap": raff_critical_gap(frame),
        "troutbeck_critical_gap": troutbeck_critical_gap(frame),
        "by_group_measures": by_group_measures(frame),
    }
