"""Bad input reaches the user as ONE line on stderr, exit code 2, no traceback, no output.

Every bad experiment is experiments/demo.yaml with one text edit, written into
``tmp_path``; expected line and column numbers are computed from the text that was
written.
"""

from __future__ import annotations

import re
import shutil
from dataclasses import dataclass
from pathlib import Path

import pytest

from bikesim.foundation.streams import VEHICLE_TYPES
from tests.conftest import DEMO, ROOT, TWO_LANE_STREET, CliResult, run_cli

DEMO_TEXT = DEMO.read_text(encoding="utf-8")
SCENARIO_LINE = "  scenario: traffic/two-lane-street\n"


def replace_once(text: str, old: str, new: str) -> str:
    assert text.count(old) == 1, f"{old!r} must occur exactly once"
    return text.replace(old, new)


def line_with(text: str, marker: str) -> int:
    """1-based number of the one line of ``text`` that contains ``marker``."""
    hits = [number for number, line in enumerate(text.splitlines(), start=1) if marker in line]
    assert len(hits) == 1, f"{marker!r} must be on exactly one line, found {hits}"
    return hits[0]


def place(text: str, marker: str, at: str | None = None) -> str:
    """``line:column`` (from 1) of ``at`` on the one line of ``text`` that contains ``marker``."""
    line = line_with(text, marker)
    source = text.splitlines()[line - 1]
    at = marker if at is None else at
    assert source.count(at) == 1, f"{at!r} must occur once on line {line}: {source!r}"
    return f"{line}:{source.index(at) + 1}"


def demo_copy(scenario: Path | str = TWO_LANE_STREET) -> str:
    """demo.yaml's text with ``traffic.scenario`` pointing at ``scenario`` (absolute)."""
    return replace_once(DEMO_TEXT, SCENARIO_LINE, f"  scenario: {scenario}\n")


def assert_one_line_error(result: CliResult, *parts: str) -> str:
    """Exit code 2, one stderr line without a traceback that contains every part."""
    assert result.returncode == 2, (result.returncode, result.stdout, result.stderr)
    assert "Traceback" not in result.stderr, result.stderr
    lines = result.stderr.strip().splitlines()
    assert len(lines) == 1, result.stderr
    line = lines[0]
    for part in parts:
        assert part in line, f"{part!r} not in {line!r}"
    return line


def run_and_validate(file: Path, tmp_path: Path, *extra: str) -> list[tuple[str, CliResult]]:
    """``bikesim run FILE --out tmp/out`` and ``bikesim validate FILE``, both from tmp_path."""
    out = tmp_path / "out"
    results = [("run", run_cli("run", file, "--out", out, *extra, cwd=tmp_path))]
    if not extra:
        results.append(("validate", run_cli("validate", file, cwd=tmp_path)))
    assert not out.exists(), f"run wrote output into {out}: {sorted(out.rglob('*'))}"
    assert not (tmp_path / "runs").exists(), "something was written into the default runs/"
    return results


@dataclass(frozen=True)
class BadEdit:
    """One change to demo.yaml and what the error line must then contain."""

    old: str
    new: str
    marker: str  # text of the new file on the line the error must point at
    field: str | None  # dotted field path, None for YAML syntax errors
    value: str | None  # the bad value as it appears in the message
    problem: str  # a piece of the explanation
    at: str  # text on that line where the error's column is: a bad scalar, else its key
    more: int = 0  # further problems counted: a misspelt required key is also a missing one


TRIAL0_NEAR = "      near: {lag: 2.0, gaps: [1.5, 2.5, 4.0, 2.0], speed: 11.2}"
TRIAL1_FAR = "      far: {lag: 3.0, gaps: [1.5, 8.0], speed: 15.6}"

BAD_EDITS = {
    "yaml-syntax-error": BadEdit(
        "  critical_gap: 3.5        # s", "  critical_gap: 3.5: 4     # s", "critical_gap: 3.5: 4",
        None, None, "YAML syntax error: mapping values are not allowed here", ": 4"),
    "yaml-tab-indent": BadEdit(
        "  pedal_torque: 40.0", "\tpedal_torque: 40.0", "\tpedal_torque", None, None,
        "a tab indents this line; YAML indents with spaces only", "\t"),
    "unknown-top-level-key": BadEdit(
        "seed: 20041243\n", "seed: 20041243\nsede: 1\n", "sede: 1", "sede", None,
        "unknown key 'sede'; did you mean 'seed'? allowed keys: name, description, seed", "sede"),
    "unknown-nested-key": BadEdit(
        "\nrider:\n", "\n  colour: red\nrider:\n", "colour: red", "bicycle.colour", None,
        "unknown key 'colour'; allowed keys: preset", "colour"),
    "unknown-lane-stream-key": BadEdit(
        TRIAL0_NEAR, TRIAL0_NEAR[:-1] + ", colour: red}", "colour: red",
        "trials[0].lanes.near.colour", None, "unknown key 'colour'; allowed keys: lag, gaps, speed",
        "colour"),
    "near-miss-rider-key": BadEdit(
        "  critical_gap: 3.5 ", "  critcal_gap: 3.5 ", "critcal_gap", "rider.critcal_gap", None,
        "unknown key 'critcal_gap'; did you mean 'critical_gap'? allowed keys: critical_gap, decision_noise",
        "critcal_gap", more=1),
    "wrong-type-int": BadEdit(
        "seed: 20041243", "seed: many", "seed: many", "seed", "'many'", "valid integer", "many"),
    "boolean-seed": BadEdit(
        "seed: 20041243", "seed: true", "seed: true", "seed", "True",
        # The seed's bound, 2**63 (a signed 64-bit integer), as a power of two.
        "true and false are booleans, not numbers; allowed: an integer, at least 0, less than "
        f"2^{(2**63).bit_length() - 1}", "true"),
    "wrong-type-float": BadEdit(
        "  rider_mass: 40.0", "  rider_mass: heavy", "rider_mass: heavy", "bicycle.rider_mass",
        "'heavy'", "valid number", "heavy"),
    "wrong-type-list": BadEdit(
        TRIAL1_FAR, TRIAL1_FAR.replace("[1.5, 8.0]", "lots"), "gaps: lots",
        "trials[1].lanes.far.gaps", "'lots'", "valid list", "lots"),
    "wrong-literal": BadEdit(
        "  preset: Hank24in", "  preset: Hank99in", "preset: Hank99in", "bicycle.preset",
        "'Hank99in'", "Hank20in", "Hank99in"),
    "negative-gap": BadEdit(
        TRIAL0_NEAR, TRIAL0_NEAR.replace("4.0", "-4.0"), "gaps: [1.5, 2.5, -4.0",
        "trials[0].lanes.near.gaps[2]", "-4.0", "greater than 0", "-4.0"),
    "zero-speed": BadEdit(
        TRIAL1_FAR, TRIAL1_FAR.replace("speed: 15.6", "speed: 0"), "gaps: [1.5, 8.0], speed: 0",
        "trials[1].lanes.far.speed", "0", "greater than 0", "0}"),
    "overlapping-vehicles": BadEdit(
        TRIAL0_NEAR,
        "      near: {lag: 2.0, gaps: [1.5, 2.5, 0.2, 2.0], speed: 20, gap_definition: front_to_front}",
        "gaps: [1.5, 2.5, 0.2", "trials[0].lanes.near.gaps[2]", "0.2", "vehicles would overlap", "0.2"),
    "balance-noise-without-leaning": BadEdit(
        "  max_cadence_rpm: 80\n", "  max_cadence_rpm: 80\n  balance_noise: 1.0\n",
        "balance_noise: 1.0", "rider.balance_noise", "1.0",
        "the rider's lean torque needs a leaning bicycle (bicycle.lateral)", "1.0"),
    "display-far-beyond-depth": BadEdit(
        "\nrider:\n", "\ndisplay: {far: 1.0e+6}\nrider:\n", "far: 1.0e+6", "display.far",
        "1000000.0", "less than or equal to 100000", "1.0e+6"),
    "unknown-lane": BadEdit(
        "      far: {lag: 4.0,", "      middle: {lag: 4.0,", "middle: {lag: 4.0",
        "trials[0].lanes.middle", "'middle'", "no such lane in scenario two-lane-street", "middle"),
}


@pytest.mark.parametrize("case", BAD_EDITS.values(), ids=BAD_EDITS.keys())
def test_bad_experiment_is_one_line(case: BadEdit, tmp_path: Path) -> None:
    text = replace_once(demo_copy(), case.old, case.new)
    file = tmp_path / "bad.yaml"
    file.write_text(text, encoding="utf-8")
    expected = [f"{file}:{place(text, case.marker, case.at)}: ", case.problem]
    if case.field is not None:
        expected.append(f": {case.field}: ")
    if case.value is not None:
        expected.append(f": {case.value}: ")
    for command, result in run_and_validate(file, tmp_path):
        line = assert_one_line_error(result, *expected)
        assert line.startswith("bikesim: error: "), (command, line)
        if case.more:
            assert line.endswith(f" (and {case.more} more problems)"), line
        else:
            assert "more problems" not in line, "one edit must give one problem"


@pytest.mark.parametrize("kind", ["missing", "folder"])
def test_missing_experiment_file(kind: str, tmp_path: Path) -> None:
    file = tmp_path / "nope.yaml"
    if kind == "folder":
        file.mkdir()
    problem = "no such file" if kind == "missing" else "is a folder"
    for _command, result in run_and_validate(file, tmp_path):
        assert_one_line_error(result, f"{file}: ", problem)


@pytest.mark.parametrize("scenario", ["absolute", "relative"])
def test_scenario_folder_that_does_not_exist(scenario: str, tmp_path: Path) -> None:
    where = str(TWO_LANE_STREET.parent / "no-such-street") if scenario == "absolute" \
        else "traffic/no-such-street"
    text = demo_copy(where)
    file = tmp_path / "bad.yaml"
    file.write_text(text, encoding="utf-8")
    at = place(text, "  scenario: ", where)
    for _command, result in run_and_validate(file, tmp_path):
        assert_one_line_error(result, f"{file}:{at}: ", ": traffic.scenario: ", f"'{where}'",
                              "no such scenario folder")


def run_validate_and_plan(file: Path, tmp_path: Path) -> list[tuple[str, CliResult]]:
    """``bikesim run``, ``validate`` and ``plan`` of ``file``, none of which may write anything."""
    return [*run_and_validate(file, tmp_path), ("plan", run_cli("plan", file, cwd=tmp_path))]


def test_a_lag_beyond_the_timeout_is_refused_with_the_times(tmp_path: Path) -> None:
    # Trial 1 of the demo (timeout 60 s by default) with its near lane's lag at 600 s.
    text = replace_once(demo_copy(), TRIAL0_NEAR, TRIAL0_NEAR.replace("lag: 2.0", "lag: 600.0"))
    file = tmp_path / "late.yaml"
    file.write_text(text, encoding="utf-8")
    car = VEHICLE_TYPES["car"].length / 11.2  # s a car at 11.2 m/s takes to pass a point
    # Rear-to-front gaps: each vehicle arrives its gap after the one ahead has passed.
    first_passes = 600.0 + car
    near_last = 600.0 + sum([1.5, 2.5, 4.0, 2.0]) + 5 * car
    far_last = 4.0 + sum([2.0, 6.0, 3.0]) + 4 * car
    for command, result in run_validate_and_plan(file, tmp_path):
        line = assert_one_line_error(
            result, f"{file}:{place(text, TRIAL0_NEAR.replace('lag: 2.0', 'lag: 600.0'), '600.0')}: ",
            ": trials[0].lanes.near.lag: 600.0: ",
            f"vehicle 1 of lane near, which ends the lag, passes its conflict point {first_passes:.3f} s "
            "after the trial starts, after the trial's timeout of 60 s, so it could never be observed")
        found = re.search(r"a timeout of at least ([0-9.]+) s", line)
        assert found is not None, (command, line)
        # Seen at SUMO's first 10 ms step at or after the last vehicle's pass.
        assert max(near_last, far_last) <= float(found[1]) < max(near_last, far_last) + 0.01, line


def test_a_timeout_shorter_than_a_sumo_step_is_refused(tmp_path: Path) -> None:
    text = replace_once(demo_copy(), TRIAL1_FAR, f"{TRIAL1_FAR}\n    timeout: 1.0e-9")
    file = tmp_path / "short.yaml"
    file.write_text(text, encoding="utf-8")
    for _command, result in run_validate_and_plan(file, tmp_path):
        assert_one_line_error(result, f"{file}:{place(text, 'timeout: 1.0e-9', '1.0e-9')}: ",
                              ": trials[1].timeout: 1e-09: ",
                              "shorter than one SUMO step (traffic.step_length 0.01 s), in which no traffic "
                              "is seen; allowed: at least ")


def largest_precise_extent(steps: float, tolerance: float) -> float:
    """The largest power of two P such that ``steps`` roundings of half the spacing of float64
    numbers below P (P·2⁻⁵³) stay within ``tolerance``."""
    extent = 1.0
    while steps * (2 * extent) * 2.0**-54 <= tolerance:
        extent *= 2
    return extent


def test_a_parametric_street_too_long_for_precise_positions_is_refused(tmp_path: Path) -> None:
    street = tmp_path / "long-street"
    shutil.copytree(ROOT / "traffic" / "one-lane", street)
    scenario = street / "scenario.yaml"
    scenario_text = replace_once(scenario.read_text(encoding="utf-8"), "length: 200.0", "length: 1.0e9")
    scenario.write_text(scenario_text, encoding="utf-8")
    file = tmp_path / "long.yaml"
    file.write_text(f"""\
name: long
seed: 1
traffic: {{scenario: "{street}"}}
rider: {{critical_gap: 3.5, pedal_torque: 40.0}}
trials:
  - lanes: {{near_1: {{lag: 30.0, gaps: [2.0, 6.0], speed: 8.0}}}}
""", encoding="utf-8")
    # An hour's trial (the longest timeout) at SUMO's finest step (1 ms), to within 1 µm.
    bound = largest_precise_extent(3600 / 0.001, 1e-6)
    assert bound == 4096
    for _command, result in run_validate_and_plan(file, tmp_path):
        assert_one_line_error(result, f"{scenario}:{place(scenario_text, 'length: 1.0e9', '1.0e9')}: ",
                              ": parametric.length: 1000000000.0: ", f"only up to {bound:g} m; allowed: "
                              f"from 60 to {bound:g} m")


def test_network_that_netconvert_rejects(tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    cache = tmp_path / "cache"
    monkeypatch.setenv("BIKESIM_CACHE_DIR", str(cache))
    street = tmp_path / "broken-street"
    shutil.copytree(TWO_LANE_STREET, street)
    edges = street / "street.edg.xml"
    edges.write_text(replace_once(edges.read_text(encoding="utf-8"),
                                  'from="east" to="west"', 'from="nowhere" to="west"'),
                     encoding="utf-8")
    file = tmp_path / "bad.yaml"
    file.write_text(demo_copy(street), encoding="utf-8")
    # netconvert names the edge and the node but not the file: the line that has both.
    line = line_with(edges.read_text(encoding="utf-8"), 'from="nowhere"')
    for _command, result in run_and_validate(file, tmp_path):
        assert_one_line_error(result, f"error: {edges}:{line}: netconvert rejected the network",
                              "'nowhere'", "is not known")
    leftovers = sorted((cache / "networks").glob("*")) if cache.exists() else []
    assert leftovers == [], "a failed build left files in the network cache"


def test_network_file_that_is_not_xml_names_the_place_netconvert_gives(
        tmp_path: Path, monkeypatch: pytest.MonkeyPatch) -> None:
    monkeypatch.setenv("BIKESIM_CACHE_DIR", str(tmp_path / "cache"))
    street = tmp_path / "broken-street"
    shutil.copytree(TWO_LANE_STREET, street)
    edges = street / "street.edg.xml"
    broken = replace_once(edges.read_text(encoding="utf-8"), 'width="3.06"/>\n    <edge id="westbound"',
                          'width="3.06"\n    <edge id="westbound"')
    edges.write_text(broken, encoding="utf-8")
    file = tmp_path / "bad.yaml"
    file.write_text(demo_copy(street), encoding="utf-8")
    for _command, result in run_and_validate(file, tmp_path):
        line = assert_one_line_error(result, f"error: {edges}:", "netconvert rejected the network: Error: "
                                     "unterminated start tag 'edge'")
        found = re.search(rf"{re.escape(str(edges))}:(\d+):(\d+): ", line)
        assert found is not None, line
        # The XML parser stops at or after the tag left open.
        assert line_with(broken, 'id="eastbound"') <= int(found[1]) <= len(broken.splitlines()), line


def test_participant_not_in_experiment(tmp_path: Path) -> None:
    text = demo_copy()
    file = tmp_path / "demo.yaml"
    file.write_text(text, encoding="utf-8")
    line = line_with(text, "participants:")
    [(_command, result)] = run_and_validate(file, tmp_path, "--participant", "P09")
    assert_one_line_error(result, f"{file}:{line}: ", ": participants: ", ": 'P09': ",
                          "unknown participant", "P01, P02")


@pytest.mark.parametrize(("verb", "problem"), [("view", "is a folder, not a trial file"),
                                               ("recover", "is a folder, not a file")])
def test_a_folder_where_a_trial_file_is_wanted_says_so(verb: str, problem: str,
                                                      tmp_path: Path) -> None:
    path = tmp_path / "trial-001.mcap.partial"
    path.mkdir()
    result = run_cli(verb, path, cwd=tmp_path)
    assert_one_line_error(result, f"{path}: ", problem)
    assert result.stdout == ""


def _foreign_mcap(path: Path) -> None:
    from mcap.writer import Writer

    with open(path, "wb") as stream:
        writer = Writer(stream)
        writer.start(profile="ros2", library="someone else")
        writer.finish()


@pytest.mark.parametrize("kind", ["text", "missing", "empty", "truncated-mcap", "foreign-mcap"])
def test_review_of_a_file_that_is_not_a_trial(kind: str, tmp_path: Path) -> None:
    path = tmp_path / "trial-001.mcap"
    problem = {"text": "not an MCAP file", "missing": "no such trial file",
               "empty": "not an MCAP file", "truncated-mcap": "unreadable or truncated",
               "foreign-mcap": "not a bikesim trial"}[kind]
    if kind == "text":
        path = tmp_path / "notes.txt"
        path.write_text("this is not MCAP\n", encoding="utf-8")
    elif kind == "empty":
        path.write_bytes(b"")
    elif kind == "truncated-mcap":
        path.write_bytes(b"\x89MCAP0\r\n" + b"\x01\x02")  # magic, then a cut-off record
    elif kind == "foreign-mcap":
        _foreign_mcap(path)
    result = run_cli("review", path, cwd=tmp_path)
    assert_one_line_error(result, f"{path}: ", problem)
    assert result.stdout == ""
