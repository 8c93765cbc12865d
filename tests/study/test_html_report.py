"""``bikesim report``: one self-contained HTML file of a study's analysis, opened in headless
Chromium as a colleague would open it: no console errors, every figure drawn, and on a
batch too small for the models a plain list of what could not be estimated, instead of a
failure. The same report is made from real trial files through ``bikesim review --parquet``.
"""

from __future__ import annotations

import re
from collections.abc import Callable
from pathlib import Path

import pandas as pd
import pytest

from bikesim.study import analysis
from tests.conftest import DEMO, run_cli
from tests.display.browser import BrowserPage, chromium, open_page

__all__ = ["chromium", "open_page"]  # fixtures


@pytest.fixture(scope="module")
def demo_batch(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """The demo's 4-participant batch folder."""
    out = tmp_path_factory.mktemp("demo-batch")
    done = run_cli("batch", DEMO, "--participants", "4", "--out", out / "batch", cwd=out)
    assert done.returncode == 0, done.stderr
    return out / "batch"


@pytest.fixture(scope="module")
def real_trials(tmp_path_factory: pytest.TempPathFactory) -> Path:
    """Two participants of the demo run by ``bikesim run``, as ``bikesim review --parquet``
    tabulates their trial files."""
    out = tmp_path_factory.mktemp("runs")
    for participant in ("P01", "P02"):
        done = run_cli("run", DEMO, "--participant", participant, "--out", out, cwd=out)
        assert done.returncode == 0, done.stderr
    table = out / "trials.parquet"
    done = run_cli("review", out, "--parquet", table, cwd=out)
    assert done.returncode == 0, done.stderr
    return table


def check_page(page: BrowserPage) -> None:
    """No console error; every figure holds a drawn SVG of some size with paths in it."""
    assert page.errors == [], page.errors
    figures = page.evaluate("""[...document.querySelectorAll('figure')].map(f => {
        const svg = f.querySelector('svg'); const box = svg ? svg.getBoundingClientRect() : null;
        return {name: f.dataset.figure, width: box ? box.width : 0, height: box ? box.height : 0,
                paths: svg ? svg.querySelectorAll('path').length : 0};
    })""")
    assert {figure["name"] for figure in figures} >= {"acceptance", "waiting", "time-to-spare"}
    for figure in figures:
        assert figure["width"] > 100 and figure["height"] > 100 and figure["paths"] > 5, figure


def test_the_demo_batch_report_opens_and_says_what_is_not_estimable(
        demo_batch: Path, tmp_path: Path, open_page: Callable[..., BrowserPage]) -> None:
    out = tmp_path / "report.html"
    done = run_cli("report", demo_batch, "--out", out)
    assert done.returncode == 0, done.stderr
    text = out.read_text(encoding="utf-8")
    # Self-contained: nothing is fetched, no script runs.
    assert not re.search(r"""(src|href)\s*=\s*["'](https?:|//)""", text)
    assert "<script" not in text
    page = open_page(out.as_uri())
    check_page(page)
    listed = page.evaluate("[...document.querySelectorAll('.not-estimable li')].map(li => li.innerText)")
    frame = analysis.read_results(demo_batch / "results.parquet")
    expected = analysis.estimates(frame)["not_estimable"]
    assert expected, "the 4-participant demo batch should leave some estimate out"
    for key, reason in expected.items():
        assert any(item.startswith(key) and reason in item for item in listed), (key, listed)
    # The experiment as resolved, its seed and the versions are in the page.
    experiment = page.evaluate("document.getElementById('experiment-resolved').innerText")
    assert '"name": "demo"' in experiment
    seed = re.search(r'"seed": (\d+)', experiment)
    assert seed is not None
    assert f"experiment seed {seed.group(1)}" in page.evaluate("document.body.innerText")
    versions = page.evaluate("document.querySelector('[data-table=versions]').innerText")
    for name in ("bikesim", "eclipse-sumo", "statsmodels", "lifelines"):
        assert name in versions


def test_a_report_from_real_trial_files(real_trials: Path, tmp_path: Path,
                                        open_page: Callable[..., BrowserPage]) -> None:
    """The table of ``bikesim review --parquet`` makes the same report, the experiment taken
    from the trial files."""
    out = tmp_path / "real.html"
    done = run_cli("report", real_trials, "--out", out)
    assert done.returncode == 0, done.stderr
    page = open_page(out.as_uri())
    check_page(page)
    body = page.evaluate("document.body.innerText")
    assert "as resolved in the trial file" in body
    assert f"{len(pd.read_parquet(real_trials))} trials of 2 participants" in body


@pytest.mark.parametrize(("make", "expected"), [
    (lambda folder: folder, "holds no results.parquet"),
    (lambda folder: folder / "missing.parquet", "cannot be read as a parquet results table"),
])
def test_a_bad_source_is_refused_in_one_line(tmp_path: Path, make: Callable[[Path], Path],
                                             expected: str) -> None:
    out = tmp_path / "report.html"
    done = run_cli("report", make(tmp_path), "--out", out)
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and expected in lines[0], done.stderr
    assert not out.exists()


def test_a_table_without_the_needed_columns_is_refused_in_one_line(tmp_path: Path) -> None:
    results = tmp_path / "results.parquet"
    pd.DataFrame({"participant": ["P01"], "trial": [1]}).to_parquet(results)
    done = run_cli("report", results, "--out", tmp_path / "report.html")
    assert done.returncode == 2
    lines = done.stderr.strip().splitlines()
    assert len(lines) == 1 and "lacks the column(s)" in lines[0], done.stderr
