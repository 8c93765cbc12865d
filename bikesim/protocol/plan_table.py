"""``bikesim plan``: a participant's full trial list as text, or every participant's as CSV.

The text is plain, fixed-width and never wrapped, so the same file, seed and
participant print the same bytes on every machine; numbers are in seconds with
three decimals (lags and gaps are whole milliseconds).
"""

from __future__ import annotations

import csv
import io
from collections.abc import Sequence
from pathlib import Path
from typing import Any

from bikesim.errors import InputError
from bikesim.foundation.streams import PairLink, StreamDesign
from bikesim.foundation.text import one_based, plural
from bikesim.protocol.conditions import format_scalar
from bikesim.protocol.load import LoadedExperiment
from bikesim.protocol.planning import TrialPlan
from bikesim.protocol.protocol import StartSettings

TRIAL_COLUMNS = ("trial", "block", "kind", "block trial", "rep", "conditions", "timeout [s]")
"""The columns of the text table before one column per lane."""

CSV_COLUMNS = ("experiment", "participant", "participant_index", "group", "vehicle_preset", "rider_mass",
               "trial", "block", "block_kind", "block_index", "block_trial", "repetition", "condition")
"""The first columns of the CSV plan; the factors, ``timeout`` and the lanes' columns follow."""

LANE_FIELDS = ("lag", "gaps", "speed", "vehicle", "gap_definition", "pairs")
"""Each lane's CSV columns, as ``<lane>.<field>``: lag and gaps [s] (gaps space-separated),
speed [m/s], vehicle type, gap definition and pair designs."""


def _seconds(value: float) -> str:
    return f"{value:.3f}"


def _pair(link: PairLink) -> str:
    """``aligned: gap 3 with far_1 gap 3`` (``rolling +1.5 s: …`` for a rolling pair), the
    gaps by their numbers from 1 as every table prints them (the file's ``near_gap`` and
    ``far_gap`` count from 0)."""
    kind = link.kind if link.kind == "aligned" else f"rolling +{link.offset:g} s"
    return (f"{kind}: gap {one_based(link.gap)} with {link.partner} gap "
            f"{one_based(link.partner_gap)}")


def lane_cell(design: StreamDesign) -> str:
    """A lane's stream in the text table: ``lag | gaps`` [s], then any pair designs."""
    gaps = " ".join(_seconds(gap) for gap in design.gaps) or "none"
    pairs = "".join(f" ({_pair(link)})" for link in design.pairs if link.role == "near")
    return f"{_seconds(design.lag)} | {gaps}{pairs}"


def _factors(plan: TrialPlan) -> str:
    return ", ".join(f"{name}={format_scalar(level)}" for name, level in plan.factors) or "—"


def _table(header: Sequence[str], rows: Sequence[Sequence[str]]) -> list[str]:
    widths = [max(len(header[i]), *(len(row[i]) for row in rows)) for i in range(len(header))]
    lines = ["  ".join(cell.ljust(width) for cell, width in zip(header, widths, strict=True)).rstrip()]
    lines += ["  ".join(cell.ljust(width) for cell, width in zip(row, widths, strict=True)).rstrip()
              for row in rows]
    return lines


def _who(loaded: LoadedExperiment, participant: str) -> str:
    record = loaded.experiment.participant(participant)
    index = loaded.participant_index(participant)
    parts = [f"index {index} of {len(loaded.experiment.participants)}"]
    if record.group is not None:
        parts.append(f"group {record.group}")
    if record.age is not None:
        parts.append(f"age {record.age:g} years")
    if record.height is not None:
        parts.append(f"height {record.height:g} m")
    if record.mass is not None:
        parts.append(f"mass {record.mass:g} kg")
    return f"participant {participant} ({', '.join(parts)})"


def start_rule_text(start: StartSettings) -> str:
    """How a trial's traffic starts, in words."""
    if start.rule == "operator_go":
        trigger = "" if start.go_port is None else f", or a UDP datagram on port {start.go_port}"
        return f"operator_go (traffic starts at the operator's Go{trigger}; simulated runs at once)"
    return (f"stopped_at_kerb (traffic starts once the rider has been below {start.speed_below:g} m/s "
            f"for {start.settle:g} s; simulated runs at once)")


def plan_lines(loaded: LoadedExperiment, participant: str) -> list[str]:
    """The text ``bikesim plan`` prints for ``participant``."""
    experiment, protocol = loaded.experiment, loaded.protocol
    plans = loaded.trials_for(participant)
    vehicle = loaded.vehicle_for(participant)
    lines = [f"experiment {experiment.name}, {_who(loaded, participant)}, seed {experiment.seed}"]
    if protocol is None:
        lines.append(f"trials: {len(plans)} listed in the experiment file, run in order")
    else:
        name = protocol.name or "(inline)"
        where = f" ({loaded.protocol_path.name})" if loaded.protocol_path is not None else ""
        end = protocol.end
        lines.append(f"protocol {name}{where}: start {start_rule_text(protocol.start_settings())}; "
                     "a trial ends when the rider has "
                     f"cleared the last lane, on a collision ({experiment.traffic.on_collision}) or at "
                     f"its timeout; inter-trial interval {protocol.inter_trial_interval:g} s; default "
                     f"timeout {end.timeout:g} s")
        lines.append(f"measures: {', '.join(protocol.measures)}")
        blocks = []
        seen: set[str] = set()
        for plan in plans:
            if plan.block not in seen:
                seen.add(plan.block)
                count = sum(1 for other in plans if other.block == plan.block)
                until = next(block.until for block in protocol.blocks if block.name == plan.block)
                size = (plural(count, "trial") if until is None else
                        f"adaptive: until {until.cleared_in_a_row} cleared in a row, at most "
                        f"{plural(count, 'trial')}")
                blocks.append(f"{plan.block} ({plan.block_kind}, {size})")
        lines.append(f"blocks in order: {', '.join(blocks)}")
        for rest in protocol.breaks:
            lasts = "until the operator's Go" if rest.until_go else f"{rest.seconds:g} s"
            lines.append(f"break after block {rest.after_block}: {lasts}")
    rule = "" if vehicle.rule is None else f", by rule {vehicle.rule} of bicycle_by_participant"
    kind = "bicycle" if vehicle.bicycle is not None else "motorcycle"
    lateral = "" if vehicle.lateral_preset is None else f" (leaning: {vehicle.lateral_preset})"
    source = {"participant": "the participant's mass", "experiment": "the experiment's",
              "preset": "the preset's"}[vehicle.rider_mass_from]
    lines.append(f"{kind}: {vehicle.preset}{lateral}{rule}; rider mass {vehicle.rider_mass:g} kg "
                 f"({source})")
    lines.append(f"plan sha256: {loaded.plan_sha256(participant)}")
    lanes = [design.lane for design in plans[0].designs] if plans else []
    header = [*TRIAL_COLUMNS, *(f"{lane} [s]: lag | gaps" for lane in lanes)]
    rows = [[str(plan.index), plan.block, plan.block_kind, str(plan.block_trial), str(plan.repetition),
             _factors(plan), f"{plan.timeout:g}", *(lane_cell(design) for design in plan.designs)]
            for plan in plans]
    lines.append("")
    lines += _table(header, rows)
    return lines


def _number(value: float) -> str:
    return repr(float(value))


def plan_rows(loaded: LoadedExperiment, participants: Sequence[str]) -> tuple[list[str], list[list[str]]]:
    """The CSV header and one row per trial of every participant in ``participants``."""
    factor_names: list[str] = []
    lanes: list[str] = [crossing.name for crossing in loaded.scenario.crossings]
    for participant in participants:
        for plan in loaded.trials_for(participant):
            for name, _level in plan.factors:
                if name not in factor_names:
                    factor_names.append(name)
    header = [*CSV_COLUMNS, *factor_names, "timeout",
              *(f"{lane}.{field}" for lane in lanes for field in LANE_FIELDS)]
    rows = []
    for participant in participants:
        record = loaded.experiment.participant(participant)
        vehicle = loaded.vehicle_for(participant)
        index = loaded.participant_index(participant)
        for plan in loaded.trials_for(participant):
            levels = dict(plan.factors)
            cells: list[Any] = [
                loaded.experiment.name, participant, index, record.group or "", vehicle.preset,
                _number(vehicle.rider_mass), plan.index, plan.block, plan.block_kind, plan.block_index,
                plan.block_trial, plan.repetition, plan.condition,
                *(format_scalar(levels[name]) if name in levels else "" for name in factor_names),
                _number(plan.timeout)]
            for design in plan.designs:
                cells += [_number(design.lag), " ".join(_number(gap) for gap in design.gaps),
                          _number(design.speed), design.vehicle_type, design.gap_definition,
                          "; ".join(_pair(link) for link in design.pairs)]
            rows.append([str(cell) for cell in cells])
    return header, rows


def plan_csv(loaded: LoadedExperiment, participants: Sequence[str]) -> str:
    """The plans of ``participants`` as CSV text, one row per trial."""
    header, rows = plan_rows(loaded, participants)
    stream = io.StringIO()
    writer = csv.writer(stream, lineterminator="\n")
    writer.writerow(header)
    writer.writerows(rows)
    return stream.getvalue()


def write_plan_csv(loaded: LoadedExperiment, participants: Sequence[str], path: Path) -> int:
    """Write the plans of ``participants`` to the new file ``path``; returns the rows written."""
    text = plan_csv(loaded, participants)
    try:
        with path.open("x", encoding="utf-8", newline="") as stream:
            stream.write(text)
    except FileExistsError:
        raise InputError("already exists; bikesim never overwrites it", file=path,
                         field="--csv") from None
    except OSError as exc:
        raise InputError(f"cannot write ({exc.strerror})", file=path, field="--csv") from None
    return text.count("\n") - 1


def plan_command(file: Path, participant: str | None, everyone: bool, csv_path: Path | None) -> list[str]:
    """What ``bikesim plan`` does; returns the lines to print."""
    from bikesim.foundation.outputs import check_new_file

    if participant is not None and everyone:
        raise InputError("give either --participant or --all, not both", field="--all")
    if csv_path is not None:
        check_new_file(csv_path, "--csv")
    from bikesim.protocol.load import load_experiment

    loaded = load_experiment(file)
    ids = list(loaded.experiment.participants)
    if participant is not None:
        loaded.participant_index(participant)
        ids = [participant]
    elif not everyone:
        ids = ids[:1]
    if csv_path is not None:
        count = write_plan_csv(loaded, ids, csv_path)
        return [f"plan of {plural(len(ids), 'participant')}, {plural(count, 'trial')}: "
                f"{csv_path}"]
    lines: list[str] = []
    for who in ids:
        if lines:
            lines.append("")
        lines += plan_lines(loaded, who)
    return lines
