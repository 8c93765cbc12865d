"""``bikesim vehicle stability``: the printed eigenvalues are the paper's, the plot is written,
bad arguments are one line with exit code 2."""

from __future__ import annotations

import re
from pathlib import Path

import matplotlib.image
import numpy as np
import pytest

from tests.conftest import run_cli
from tests.vehicles.test_whipple import CAPSIZE_SPEED, TABLE_2, WEAVE_SPEED

_NUMBER = r"-?\d+\.\d+"
_CELL = re.compile(rf"({_NUMBER})(?: ([+-]) ({_NUMBER})i)?")


def _rows(stdout: str) -> dict[float, list[complex]]:
    """The table's rows as speed → eigenvalues, parsed from the printed text."""
    rows = {}
    for line in stdout.splitlines():
        cells = [cell.strip() for cell in line.strip("│ ").split("│")]
        if len(cells) != 5 or not re.fullmatch(r"\d+(\.\d+)?", cells[0]):
            continue
        values = []
        for cell in cells[1:]:
            match = _CELL.fullmatch(cell)
            assert match, cell
            real, sign, imag = match.groups()
            values.append(complex(float(real), 0.0 if imag is None else float(sign + imag)))
        rows[float(cells[0])] = values
    return rows


def test_printed_eigenvalues_and_critical_speeds_are_meijaard_2007s(tmp_path: Path) -> None:
    plot = tmp_path / "benchmark.png"
    done = run_cli("vehicle", "stability", "Meijaard2007", "--speeds", "0:10:1", "--plot", plot)
    assert done.returncode == 0, done.stderr
    rows = _rows(done.stdout)
    assert sorted(rows) == [float(v) for v in range(11)]
    for speed, published in TABLE_2.items():  # Meijaard et al. 2007, Table 2
        np.testing.assert_allclose(np.sort_complex(rows[speed]), np.sort_complex(published),
                                   rtol=0, atol=1e-8)
    weave = float(re.search(r"weave speed: (\S+) m/s", done.stdout).group(1))  # type: ignore[union-attr]
    capsize = float(re.search(r"capsize speed: (\S+) m/s", done.stdout).group(1))  # type: ignore[union-attr]
    assert abs(weave - WEAVE_SPEED) < 1e-7
    assert abs(capsize - CAPSIZE_SPEED) < 1e-7
    image = matplotlib.image.imread(plot)
    assert image.ndim == 3 and image.shape[0] > 300 and image.shape[1] > 500
    # Not a blank canvas: the curves and the shaded self-stable range are drawn.
    assert len(np.unique(image.reshape(-1, image.shape[2]), axis=0)) > 20


def test_speeds_include_the_end_point() -> None:
    done = run_cli("vehicle", "stability", "Meijaard2007Scaled20in", "--speeds", "0.5:2:0.5")
    assert done.returncode == 0, done.stderr
    assert sorted(_rows(done.stdout)) == [0.5, 1.0, 1.5, 2.0]


@pytest.mark.parametrize(("args", "needle"), [
    (("NoSuchBicycle",), "PRESET: 'NoSuchBicycle': is not a bicycle preset; choose one of Meijaard2007"),
    (("Meijaard2007", "--speeds", "0:10"), "--speeds: '0:10': must be FIRST:LAST:STEP"),
    (("Meijaard2007", "--speeds", "5:1:1"), "--speeds: '5:1:1': needs 0 <= FIRST <= LAST"),
    (("Meijaard2007", "--speeds", "0:1:0"), "--speeds: '0:1:0': STEP must be > 0"),
    (("Meijaard2007", "--plot", "no-such-folder/plot.png"), "its folder does not exist"),
    (("Meijaard2007", "--plot", "plot.txt"), "must end in .png, .pdf, .svg"),
])
def test_bad_arguments_are_one_line_and_exit_2(tmp_path: Path, args: tuple[str, ...],
                                               needle: str) -> None:
    done = run_cli("vehicle", "stability", *args, cwd=tmp_path)
    assert done.returncode == 2
    assert done.stdout == ""
    assert len(done.stderr.strip().splitlines()) == 1
    assert needle in done.stderr
    assert list(tmp_path.iterdir()) == []
