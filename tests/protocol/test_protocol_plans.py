"""Protocols through the real loader: factorials, tables, CSV files, orders, counterbalancing,
participants' records and bicycles, and the plan's identity.

Each experiment is written into ``tmp_path`` with its protocol inline or beside it, on
the one-lane street (lane ``near_1``, 30 km/h).
"""

from __future__ import annotations

import itertools
import json
import textwrap
from collections import Counter
from pathlib import Path

import numpy as np
import pytest

from bikesim.protocol.design import latin_square
from bikesim.protocol.load import LoadedExperiment, load_experiment
from bikesim.record.mcap import read_trial
from bikesim.session.trial import run_trial
from bikesim.vehicles.longitudinal import PRESETS
from bikesim.vehicles.whipple import PRESETS as WHIPPLE_PRESETS
from tests.conftest import DEMO, ROOT

ONE_LANE = ROOT / "traffic" / "one-lane"

STREAM = """\
stream:
  lanes:
    near_1: {lag: 2.0, speed: {factor: speed}, gaps: [{factor: gap}, 2.0]}
"""

FACTORIAL = STREAM + """\
blocks:
  - name: test
    factors:
      speed: [6.0, 7.0, 8.0]
      gap: [2.0, 3.0, 4.0, 5.0]
    repetitions: 2
    order: random
"""


def experiment_text(protocol: str, *, participants: str = "[P01, P02, P03, P04]", bicycle: str = "",
                    seed: int = 7) -> str:
    """An experiment on the one-lane street whose protocol is ``protocol`` (YAML, inline) or a
    path (one line)."""
    body = (f"protocol: {protocol}\n" if "\n" not in protocol.strip()
            else "protocol:\n" + textwrap.indent(protocol, "  "))
    return f"""\
name: designs
seed: {seed}
traffic: {{scenario: "{ONE_LANE}"}}
bicycle: {{bike_mass: 12.0, gear_ratio: 2.0{bicycle}}}
rider: {{critical_gap: 3.5, reaction_time: 0.5, pedal_torque: 60.0}}
participants: {participants}
{body}"""


def load(tmp_path: Path, text: str, name: str = "experiment.yaml") -> LoadedExperiment:
    path = tmp_path / name
    path.write_text(text, encoding="utf-8")
    return load_experiment(path)


def conditions_of(loaded: LoadedExperiment, participant: str) -> list[tuple[tuple[str, object], ...]]:
    return [plan.factors for plan in loaded.trials_for(participant)]


def test_a_3_by_4_factorial_twice_gives_24_trials_each_condition_twice(tmp_path: Path) -> None:
    loaded = load(tmp_path, experiment_text(FACTORIAL))
    expected = {(("speed", s), ("gap", g)) for s in (6.0, 7.0, 8.0) for g in (2.0, 3.0, 4.0, 5.0)}
    for participant in loaded.experiment.participants:
        plans = loaded.trials_for(participant)
        assert len(plans) == 24
        assert [plan.index for plan in plans] == list(range(1, 25))
        counts = Counter(plan.factors for plan in plans)
        assert set(counts) == expected and set(counts.values()) == {2}
        for plan in plans:
            # Each trial's stream is the template filled in with its own condition.
            levels = dict(plan.factors)
            [design] = plan.designs
            assert design.speed == levels["speed"] and design.gaps == (levels["gap"], 2.0)
            assert design.lag == 2.0 and plan.timeout == 60.0
        assert sorted(plan.repetition for plan in plans) == [1] * 12 + [2] * 12
    # Random orders differ between participants (12 conditions twice: a tie is hopeless).
    orders = {tuple(conditions_of(loaded, p)) for p in loaded.experiment.participants}
    assert len(orders) == 4


def test_the_same_file_and_seed_give_the_same_plans_and_another_seed_others(tmp_path: Path) -> None:
    first = load(tmp_path, experiment_text(FACTORIAL), "a.yaml")
    again = load(tmp_path, experiment_text(FACTORIAL), "b.yaml")
    other = load(tmp_path, experiment_text(FACTORIAL, seed=8), "c.yaml")
    for participant in ("P01", "P04"):
        assert first.trials_for(participant) == again.trials_for(participant)
        assert first.plan_sha256(participant) == again.plan_sha256(participant)
        assert conditions_of(first, participant) != conditions_of(other, participant)


def test_a_random_block_order_is_fisher_yates_from_the_documented_seed_sequence(tmp_path: Path) -> None:
    loaded = load(tmp_path, experiment_text(FACTORIAL, seed=99))
    # Block 0's order for participant 2: SeedSequence([seed, 2], spawn_key=(2, 0)), one
    # uniform per place, Fisher–Yates over the 24 trials (conditions in factorial order,
    # the first factor slowest, twice).
    rng = np.random.default_rng(np.random.SeedSequence([99, 2], spawn_key=(2, 0)))
    uniforms = rng.random(24)
    trials = [c for _ in range(2) for c in range(12)]
    for i in range(23, 0, -1):
        j = min(int(uniforms[i] * (i + 1)), i)
        trials[i], trials[j] = trials[j], trials[i]
    assert [plan.condition for plan in loaded.trials_for("P03")] == trials


def test_a_fixed_order_runs_the_factorial_in_order_repetitions_one_after_the_other(tmp_path: Path) -> None:
    loaded = load(tmp_path, experiment_text(FACTORIAL.replace("order: random", "order: fixed")))
    plans = loaded.trials_for("P02")
    assert [plan.condition for plan in plans] == list(range(12)) * 2
    assert plans[0].factors == (("speed", 6.0), ("gap", 2.0))
    assert plans[1].factors == (("speed", 6.0), ("gap", 3.0))  # the last factor varies fastest
    assert plans[13].repetition == 2 and plans[13].block_trial == 14


def test_random_orders_meet_their_constraints_for_every_participant(tmp_path: Path) -> None:
    protocol = FACTORIAL.replace("    order: random\n", """\
    order:
      kind: random
      constraints:
        - {factor: speed, max_run: 1}
        - {factor: gap, min_distance: 3}
        - {min_distance: 6}
""")
    participants = "[" + ", ".join(f"P{n:02d}" for n in range(1, 13)) + "]"
    loaded = load(tmp_path, experiment_text(protocol, participants=participants))
    for participant in loaded.experiment.participants:
        plans = loaded.trials_for(participant)
        speeds = [dict(plan.factors)["speed"] for plan in plans]
        gaps = [dict(plan.factors)["gap"] for plan in plans]
        assert all(a != b for a, b in itertools.pairwise(speeds)), speeds
        assert all(gaps[i] != gaps[j] for i in range(24) for j in range(i + 1, min(i + 3, 24))), gaps
        conditions = [plan.condition for plan in plans]
        assert all(conditions[i] != conditions[j] for i in range(24) for j in range(i + 1, min(i + 6, 24)))


LATIN = STREAM + """\
blocks:
  - name: test
    factors:
      speed: [8.0]
      gap: [2.0, 3.0, 4.0, 5.0]
    order: latin_square
    repetitions: 2
"""


def test_a_latin_square_over_4_conditions_balances_positions_and_carry_over(tmp_path: Path) -> None:
    participants = "[" + ", ".join(f"P{n:02d}" for n in range(1, 9)) + "]"
    loaded = load(tmp_path, experiment_text(LATIN, participants=participants))
    rows = [[plan.condition for plan in loaded.trials_for(p)] for p in loaded.experiment.participants]
    for number, row in enumerate(rows):
        # Participant p takes row p mod 4, each repetition in the row's order.
        assert row == list(latin_square(4)[number % 4]) * 2
    square = [row[:4] for row in rows[:4]]
    for position in range(4):
        assert sorted(row[position] for row in square) == [0, 1, 2, 3]
    pairs = Counter((row[i], row[i + 1]) for row in square for i in range(3))
    assert pairs == {(a, b): 1 for a in range(4) for b in range(4) if a != b}
    assert rows[4] == rows[0]


def test_block_order_counterbalances_the_test_blocks_and_keeps_practice_first(tmp_path: Path) -> None:
    protocol = STREAM + """\
block_order: latin_square
blocks:
  - {name: practice, kind: practice, factors: {speed: [8.0], gap: [6.0]}}
  - {name: slow, factors: {speed: [6.0], gap: [3.0, 4.0]}}
  - {name: medium, factors: {speed: [7.0], gap: [3.0, 4.0]}}
  - {name: fast, factors: {speed: [8.0], gap: [3.0, 4.0]}}
"""
    participants = "[" + ", ".join(f"P{n:02d}" for n in range(1, 7)) + "]"
    loaded = load(tmp_path, experiment_text(protocol, participants=participants))
    orders = []
    for participant in loaded.experiment.participants:
        blocks = list(dict.fromkeys(plan.block for plan in loaded.trials_for(participant)))
        assert blocks[0] == "practice"
        orders.append(tuple(blocks[1:]))
    # Three test blocks: Williams' design for odd n, 6 rows (the square and its mirror).
    names = ("slow", "medium", "fast")
    assert orders == [tuple(names[i] for i in row) for row in latin_square(3)]
    assert len(set(orders)) == 6


def test_a_condition_table_selects_conditions_and_maps_labels_to_values(tmp_path: Path) -> None:
    protocol = """\
stream:
  lanes:
    near_1: {factor: traffic}
blocks:
  - name: test
    factors:
      traffic:
        sparse: {lag: 3.0, speed: 6.0, gaps: [5.0]}
        dense: {lag: 1.0, speed: 8.0, gaps: [1.5, 1.5, 4.0]}
      gap_label: [a, b]
    conditions:
      - {traffic: dense, gap_label: a}
      - {gap_label: b, traffic: sparse}
"""
    loaded = load(tmp_path, experiment_text(protocol))
    plans = loaded.trials_for("P01")
    assert [plan.factors for plan in plans] == [(("traffic", "dense"), ("gap_label", "a")),
                                                (("traffic", "sparse"), ("gap_label", "b"))]
    assert plans[0].designs[0].gaps == (1.5, 1.5, 4.0) and plans[0].designs[0].lag == 1.0
    assert plans[1].designs[0].speed == 6.0


def test_a_csv_condition_file_is_read_and_written_into_the_resolved_protocol(tmp_path: Path) -> None:
    (tmp_path / "gaps.csv").write_text("speed,gap,note\n6.0,2.5,short\n8,4,long\n\n", encoding="utf-8")
    (tmp_path / "design.yaml").write_text(STREAM + """\
blocks:
  - name: test
    conditions_file: gaps.csv
    repetitions: 2
""", encoding="utf-8")
    loaded = load(tmp_path, experiment_text("design.yaml"))
    plans = loaded.trials_for("P01")
    assert [plan.factors for plan in plans] == [
        (("speed", 6.0), ("gap", 2.5), ("note", "short")), (("speed", 8), ("gap", 4), ("note", "long"))] * 2
    assert plans[1].designs[0].gaps == (4.0, 2.0)
    assert loaded.protocol_path == tmp_path / "design.yaml"
    resolved = loaded.experiment.model_dump(mode="json")["protocol"]["blocks"][0]
    assert resolved["conditions_file"] is None
    assert resolved["conditions"] == [{"speed": 6.0, "gap": 2.5, "note": "short"},
                                      {"speed": 8, "gap": 4, "note": "long"}]
    # The resolved experiment, and so its hash, changes with the CSV file's content.
    before = loaded.sha256
    (tmp_path / "gaps.csv").write_text("speed,gap,note\n6.0,2.5,short\n8,4.5,long\n", encoding="utf-8")
    assert load(tmp_path, experiment_text("design.yaml")).sha256 != before


def test_a_practice_block_without_factors_repeats_its_own_stream(tmp_path: Path) -> None:
    protocol = STREAM + """\
end: {timeout: 12.0, on_collision: log}
blocks:
  - name: warm-up
    kind: practice
    repetitions: 3
    stream: {lanes: {near_1: {lag: 4.0, speed: 8.0, gaps: [6.0]}}, timeout: 20.0}
  - name: test
    factors: {speed: [8.0], gap: [3.0]}
"""
    loaded = load(tmp_path, experiment_text(protocol))
    plans = loaded.trials_for("P01")
    assert [(plan.block, plan.block_kind, plan.block_trial, plan.repetition) for plan in plans] == [
        ("warm-up", "practice", 1, 1), ("warm-up", "practice", 2, 2), ("warm-up", "practice", 3, 3),
        ("test", "test", 1, 1)]
    assert [plan.timeout for plan in plans] == [20.0, 20.0, 20.0, 12.0]  # the template's, else end's
    assert plans[3].index == 4 and plans[3].factors == (("speed", 8.0), ("gap", 3.0))
    assert loaded.experiment.traffic.on_collision == "log"  # the protocol's end rule


def test_listed_trials_are_one_fixed_block(tmp_path: Path) -> None:
    loaded = load_experiment(DEMO)
    plans = loaded.trials_for("P02")
    assert [(p.index, p.block, p.block_kind, p.block_trial, p.condition) for p in plans] == [
        (1, "trials", "test", 1, 0), (2, "trials", "test", 2, 1), (3, "trials", "test", 3, 2)]
    assert loaded.protocol is None and plans[0].record()["lanes"] == plans[0].conditions()


RULES = STREAM + """\
bicycle_by_participant:
  - {max_height: 1.45, preset: Hank20in}
  - {min_age: 18, preset: Hank26in}
  - {preset: Hank24in}
blocks:
  - {name: test, factors: {speed: [8.0], gap: [3.0]}}
"""


def test_participants_get_their_bicycle_by_rule_and_their_mass_as_rider_mass(tmp_path: Path) -> None:
    participants = """
  - {id: P01, age: 9, height: 1.38, mass: 31.0}
  - {id: P02, age: 13, height: 1.58, mass: 47.5}
  - {id: P03, age: 30, height: 1.80}"""
    loaded = load(tmp_path, experiment_text(RULES, participants=participants, bicycle=", rider_mass: 60.0"))
    vehicles = {p: loaded.vehicle_for(p) for p in ("P01", "P02", "P03")}
    assert [(v.preset, v.rule, v.rider_mass, v.rider_mass_from) for v in vehicles.values()] == [
        ("Hank20in", 0, 31.0, "participant"), ("Hank24in", 2, 47.5, "participant"),
        ("Hank26in", 1, 60.0, "experiment")]
    mine = loaded.for_participant("P01")
    assert mine.bicycle == PRESETS["Hank20in"].with_overrides(bike_mass=12.0, gear_ratio=2.0,
                                                              rider_mass=31.0)
    assert loaded.for_participant("P03").bicycle == PRESETS["Hank26in"].with_overrides(
        bike_mass=12.0, gear_ratio=2.0, rider_mass=60.0)
    # The experiment's own bicycle stays what its section says.
    assert loaded.bicycle == PRESETS["Hank24in"].with_overrides(bike_mass=12.0, gear_ratio=2.0,
                                                                rider_mass=60.0)
    record = loaded.experiment.participant("P02")
    assert (record.age, record.height, record.mass) == (13.0, 1.58, 47.5)


def test_a_rule_chooses_the_leaning_bicycles_whipple_preset_too(tmp_path: Path) -> None:
    protocol = RULES.replace("preset: Hank20in}", "preset: Hank20in, lateral_preset: Meijaard2007Scaled20in}")
    participants = "[{id: P01, age: 9, height: 1.3}, {id: P02, age: 14, height: 1.6}]"
    loaded = load(tmp_path, experiment_text(protocol, participants=participants,
                                            bicycle=", lateral: {overrides: {w: 0.9}}"))
    child, teen = loaded.vehicle_for("P01"), loaded.vehicle_for("P02")
    assert (child.lateral_preset, teen.lateral_preset) == ("Meijaard2007Scaled20in", "Meijaard2007Scaled24in")
    assert child.lateral == WHIPPLE_PRESETS["Meijaard2007Scaled20in"].with_overrides(w=0.9)
    assert teen.lateral == loaded.lateral == WHIPPLE_PRESETS["Meijaard2007Scaled24in"].with_overrides(w=0.9)
    assert loaded.for_participant("P01").lateral == child.lateral


def test_a_trial_file_names_the_bicycle_a_rule_chose(tmp_path: Path) -> None:
    """The resolved experiment in the file keeps its own bicycle section; the trial's
    metadata says which bicycle this participant rode."""
    protocol = RULES.replace("preset: Hank20in}", "preset: Hank20in, lateral_preset: Meijaard2007Scaled20in}")
    participants = "[{id: P01, age: 9, height: 1.3, mass: 30.0}]"
    loaded = load(tmp_path, experiment_text(protocol, participants=participants,
                                            bicycle=", lateral: {}"))
    mine = loaded.for_participant("P01")
    result = run_trial(mine, mine.trials_for("P01")[0], "P01", tmp_path / "trial-001.mcap")
    assert result.error is None
    vehicle = json.loads(read_trial(tmp_path / "trial-001.mcap").metadata["trial_start"]["vehicle"])
    assert vehicle == {"preset": "Hank20in", "rule": 0, "lateral_preset": "Meijaard2007Scaled20in",
                       "rider_mass": 30.0, "rider_mass_from": "participant"}


def test_a_plan_hash_ignores_participants_added_at_the_end_but_not_a_changed_stream(tmp_path: Path) -> None:
    base = load(tmp_path, experiment_text(FACTORIAL, participants="[P01, P02]"), "a.yaml")
    more = load(tmp_path, experiment_text(FACTORIAL, participants="[P01, P02, P03]"), "b.yaml")
    assert base.plan_sha256("P02") == more.plan_sha256("P02")
    assert base.sha256 != more.sha256  # the study's own hash covers the participant list
    changed = load(tmp_path, experiment_text(FACTORIAL.replace("2.0]}", "2.5]}"),
                                             participants="[P01, P02]"), "c.yaml")
    assert changed.plan_sha256("P02") != base.plan_sha256("P02")
    inserted = load(tmp_path, experiment_text(FACTORIAL, participants="[P00, P01, P02]"), "d.yaml")
    assert inserted.plan_sha256("P02") != base.plan_sha256("P02")  # its index, so its draws, moved
    identity = base.plan_identity("P01")
    assert identity["participant"] == {"index": 0, "id": "P01"}
    assert [trial["trial"] for trial in identity["trials"]] == list(range(1, 25))
    assert "participants" not in identity["experiment"]


@pytest.mark.parametrize("name", ["gap-choice-single-lane", "two-lane-opposing", "motorcycle-lane-change"])
def test_the_example_protocols_resolve_into_their_experiments(name: str) -> None:
    loaded = load_experiment(ROOT / "experiments" / f"{name}.yaml")
    assert loaded.protocol is not None and loaded.protocol.name == name
    assert loaded.protocol_path == ROOT / "protocols" / f"{name}.yaml"
    assert "protocol:\n  name: " + name in loaded.resolved_yaml


def test_an_experiment_without_participants_has_the_one_default_participant(tmp_path: Path) -> None:
    text = experiment_text(FACTORIAL)
    text = text[:text.index("participants:")] + text[text.index("protocol:"):]
    loaded = load(tmp_path, text)
    assert loaded.experiment.participants == ["P01"]
    assert "participants:\n- P01\n" in loaded.resolved_yaml
    assert len(loaded.trials_for("P01")) == 24 and loaded.plan_sha256("P01")
