"""The protocol file and the participant records of an experiment file.

A protocol is the study's design, reusable across experiments: blocks of practice
or test trials, each with factors and levels (a full factorial, an explicit
condition table, or a CSV condition file as in PsychoPy), repetitions, the order
of conditions and of blocks (fixed, random with constraints, or counterbalanced
across participants by a Latin square, Williams 1949), the stream template that
turns a condition into a trial's traffic, start and end rules, the inter-trial
interval, the measures to report, and the rules that choose a participant's
bicycle. ``protocols/README.md`` describes the file; the checks that need more
than one field, and the plans, are in :mod:`bikesim.protocol.conditions`,
:mod:`bikesim.protocol.design` and :mod:`bikesim.protocol.planning`.
"""

from __future__ import annotations

import math
from typing import Annotated, Any, Literal, get_args

from pydantic import (
    BeforeValidator,
    Discriminator,
    Field,
    GetCoreSchemaHandler,
    StringConstraints,
    Tag,
    ValidatorFunctionWrapHandler,
    WrapValidator,
)
from pydantic_core import PydanticCustomError, core_schema

from bikesim.foundation.limits import MAX_TIMEOUT
from bikesim.foundation.model import StrictModel
from bikesim.foundation.names import Name, PresetName, WhipplePresetName

FactorName = Annotated[str, StringConstraints(pattern=r"^[A-Za-z_][A-Za-z0-9_]*$", max_length=64)]
"""A factor's name: letters, digits and ``_``, not starting with a digit (a CSV column
and the name a stream template refers to)."""

RESERVED_FACTOR_NAMES = frozenset({
    "experiment", "participant", "participant_index", "group", "trial", "block", "block_kind",
    "block_index", "block_trial", "repetition", "condition", "timeout", "vehicle_preset",
    "rider_mass"})
"""Names a factor may not take: they are columns of every plan table (``bikesim plan --csv``)."""



def _scalar(value: Any, handler: ValidatorFunctionWrapHandler) -> Any:
    # One clear error instead of one per member of the union.
    if not isinstance(value, bool | int | float | str):
        raise PydanticCustomError("scalar", "must be a number, a text or a boolean")
    if isinstance(value, float) and not math.isfinite(value):
        raise PydanticCustomError("scalar", "must be a finite number")
    return handler(value)


Scalar = Annotated[bool | int | float | str, WrapValidator(_scalar)]
"""A level or a cell of a condition table: a number, a text or a boolean."""


class ParticipantRecord(StrictModel):
    """One participant: id, and optionally group, age [years], mass [kg] and height [m].

    mass is the rider's mass of the vehicle's longitudinal model: it overrides the
    bicycle's ``rider_mass`` (and the motorcycle's ``rider_mass`` longitudinal override)
    for this participant; age and height choose the bicycle by the protocol's
    ``bicycle_by_participant`` rules; group is a label for the analysis.
    """

    id: Name
    group: Name | None = None
    age: float | None = Field(None, gt=0, le=120, description="years")
    mass: float | None = Field(None, gt=0, le=250, description="kg")
    height: float | None = Field(None, gt=0.5, le=2.5, description="m")


class ParticipantId(str):
    """A participant's id that carries the participant's record.

    It is the plain id string wherever ids are used (folder names, look-ups, logs);
    ``record`` holds the rest of the entry. In the file an entry of ``participants`` is
    an id (``P01``) or a record (``{id: P02, age: 9.5, height: 1.38, mass: 31}``); it is
    written back the same way (a record only when it holds more than the id).
    """

    record: ParticipantRecord

    def __new__(cls, record: ParticipantRecord | str) -> ParticipantId:
        if isinstance(record, str):
            record = ParticipantRecord(id=record)
        self = super().__new__(cls, record.id)
        self.record = record
        return self

    def __getnewargs__(self) -> tuple[Any, ...]:
        # Pickling (batch studies on other processes) must keep the record.
        return (self.record,)

    @classmethod
    def __get_pydantic_core_schema__(cls, source: Any, handler: GetCoreSchemaHandler
                                     ) -> core_schema.CoreSchema:
        record = handler.generate_schema(ParticipantRecord)

        def entry(value: Any) -> Any:
            if isinstance(value, ParticipantId):
                return value.record
            # A plain id is a record with nothing but the id, so its errors point at the id.
            return {"id": value} if isinstance(value, str) else value

        def dump(value: str) -> Any:
            # A plain id (a default, or one set in code) is a record of the id alone.
            if not isinstance(value, ParticipantId):
                return str(value)
            data = value.record.model_dump(exclude_none=True)
            return str(value) if set(data) == {"id"} else data

        return core_schema.no_info_before_validator_function(
            entry, core_schema.no_info_after_validator_function(cls, record),
            json_schema_input_schema=core_schema.union_schema(
                [handler.generate_schema(Name), record]),
            serialization=core_schema.plain_serializer_function_ser_schema(dump))


class _ParticipantEntry:
    """Validates an entry of ``participants`` into a :class:`ParticipantId`."""

    mapping_model = ParticipantRecord
    """What an entry given as a mapping is, for the checks that walk a file's data
    (:mod:`bikesim.foundation.validation`)."""

    def __get_pydantic_core_schema__(self, source: Any, handler: GetCoreSchemaHandler
                                     ) -> core_schema.CoreSchema:
        return ParticipantId.__get_pydantic_core_schema__(source, handler)


ParticipantEntry = Annotated[str, _ParticipantEntry()]
"""An entry of ``participants``: an id or a :class:`ParticipantRecord`, held as the id (a
:class:`ParticipantId`, so code that only needs ids sees plain strings)."""


def participant_record(entry: str) -> ParticipantRecord:
    """The record of an entry of ``participants`` (the bare id when it has none)."""
    return entry.record if isinstance(entry, ParticipantId) else ParticipantRecord(id=entry)


class BicycleRule(StrictModel):
    """One rule of ``bicycle_by_participant``: the bicycle of the participants it matches.

    A rule matches a participant when every bound it gives holds, bounds included:
    ``min_age ≤ age ≤ max_age`` [years], ``min_height ≤ height ≤ max_height`` [m], and
    ``group`` equal. The first rule that matches wins; a rule with no bounds matches
    everyone (the default, last). A participant whose record lacks a field a rule tests
    is refused, so that nobody silently rides the default. preset: the longitudinal
    preset (Powell, Stroh & Thomas pick a 20, 24 or 26-inch bicycle by the child's age and
    height); lateral_preset: the Whipple preset for a leaning bicycle (``bicycle.lateral``),
    unused when the bicycle does not lean.
    """

    min_age: float | None = Field(None, ge=0, le=120, description="years")
    max_age: float | None = Field(None, ge=0, le=120, description="years")
    min_height: float | None = Field(None, ge=0, le=2.5, description="m")
    max_height: float | None = Field(None, ge=0, le=2.5, description="m")
    group: Name | None = None
    preset: PresetName
    lateral_preset: WhipplePresetName | None = None


class OrderConstraint(StrictModel):
    """A constraint on a random order.

    factor: whose levels it looks at (left out: whole conditions); max_run: at most this
    many trials in a row with the same level (1: never twice in a row); min_distance: two
    trials with the same level at least this many positions apart (2: never adjacent,
    3: at least two other trials between them). At least one of the two.
    """

    factor: FactorName | None = None
    max_run: int | None = Field(None, ge=1, le=10000)
    min_distance: int | None = Field(None, ge=1, le=10000)


def _order_kind(value: Any) -> Any:
    # ``order: random`` is short for ``order: {kind: random}``.
    return {"kind": value} if isinstance(value, str) else value


class OrderSettings(StrictModel):
    """The order of a block's trials, or of the test blocks (``block_order``).

    kind ``fixed``: as listed (a factorial's first factor varies slowest), repetitions one
    after the other; ``random``: shuffled for each participant, with ``constraints``
    (:class:`OrderConstraint`); ``latin_square``: the participant's row of a Latin square
    over the conditions (or test blocks), by the participant's index, each repetition in
    the row's order. With ``carryover`` (the default) the square is Williams' (1949),
    balanced for first-order carry-over: each condition follows every other exactly once
    over the square's rows, which are as many as the conditions when that number is even
    and twice as many (the square and its mirror image) when it is odd; without, the
    cyclic square (each condition once in every position). The experiment must list a
    multiple of the square's rows of participants, unless ``allow_incomplete``.
    """

    kind: Literal["fixed", "random", "latin_square"] = "fixed"
    constraints: list[OrderConstraint] = Field(default_factory=list, max_length=16)
    carryover: bool = True
    allow_incomplete: bool = False


Order = Annotated[OrderSettings, BeforeValidator(
    _order_kind, json_schema_input_type=Literal["fixed", "random", "latin_square"] | OrderSettings)]
"""``fixed``, ``random``, ``latin_square``, or a mapping of :class:`OrderSettings`."""


class EndRules(StrictModel):
    """How a trial ends. It always ends when the rider's rear wheel clears the far edge of
    the last lane (outcome ``cleared``); timeout [s]: no crossing within this time
    (outcome ``timeout``) unless the stream template gives its own ``timeout``;
    on_collision: ``end_trial`` (outcome ``collision``) or ``log`` (the trial goes on),
    the experiment's ``traffic.on_collision`` (left out: the experiment's)."""

    timeout: float = Field(60.0, gt=0, le=MAX_TIMEOUT)
    on_collision: Literal["end_trial", "log"] | None = None


LevelLabel = Annotated[str, StringConstraints(min_length=1, max_length=64)]


def _levels_kind(value: Any) -> str | None:
    if isinstance(value, list):
        return "levels"
    return "labelled levels" if isinstance(value, dict) else None


Levels = Annotated[
    Annotated[list[Scalar], Field(min_length=1, max_length=1000), Tag("levels")]
    | Annotated[dict[LevelLabel, Any], Field(min_length=1, max_length=1000), Tag("labelled levels")],
    Discriminator(_levels_kind, custom_error_type="levels",
                  custom_error_message="must be a list of levels or a mapping of level labels to values")]
"""A factor's levels: a list of numbers or texts (each its own label), or a mapping from
labels to values of any shape (a number, a lane's stream, a pair design…)."""

MeasureName = Literal[
    "outcome", "reason", "duration", "accepted_gap", "start_delay", "start_moving", "decision",
    "crossing_time", "time_to_spare", "min_distance", "min_ttc", "max_timing_error",
    "collisions", "sumo_collisions"]
"""A measure of the trial summary (DESIGN.md, Measures): ``time_to_spare``, ``min_distance``,
``min_ttc`` and ``max_timing_error`` are per lane, the rest per trial."""

DEFAULT_MEASURES: tuple[MeasureName, ...] = (
    "outcome", "accepted_gap", "start_delay", "crossing_time", "time_to_spare", "min_distance",
    "min_ttc", "collisions")


class PracticeCriterion(StrictModel):
    """When an adaptive practice block ends: once the rider has cleared ``cleared_in_a_row``
    trials of the block in a row (outcome ``cleared``), or after ``max_trials`` trials,
    whichever comes first. The block is planned as ``max_trials`` trials (its conditions in
    its order, repeated as often as needed); the trials a met criterion leaves are not run.
    The decision is taken from the outcomes in ``session.jsonl`` alone, so a resumed
    session reaches the same one."""

    cleared_in_a_row: int = Field(ge=1, le=1000)
    max_trials: int = Field(ge=1, le=10000)


class BlockSettings(StrictModel):
    """A block of trials.

    kind: ``practice`` or ``test``. The conditions are, at most one way:

    - ``factors``: the full factorial of every factor's levels (:data:`Levels`);
    - ``conditions``: an explicit table, one mapping of factor to value per condition;
    - ``conditions_file``: the same table as a CSV file (a header of factor names, one
      row per condition, numbers read as numbers), found from the protocol file's folder
      upwards;
    - ``factors`` with ``conditions`` or ``conditions_file``: the table's cells are the
      factors' level labels, a chosen subset of the factorial;
    - none: one condition without factors (a practice block of a fixed stream).

    repetitions: how often each condition runs; order: :class:`OrderSettings`; stream:
    the stream template of this block's trials, instead of the protocol's; until: a
    practice block's :class:`PracticeCriterion` (the block is then adaptive, and its
    ``max_trials`` take the place of ``repetitions``).
    """

    name: Name
    kind: Literal["practice", "test"] = "test"
    factors: Annotated[dict[FactorName, Levels], Field(min_length=1, max_length=16)] | None = None
    conditions: Annotated[list[dict[FactorName, Scalar]], Field(min_length=1, max_length=10000)] | None = None
    conditions_file: Annotated[str, StringConstraints(min_length=1)] | None = None
    repetitions: int = Field(1, ge=1, le=1000)
    order: Order = OrderSettings()
    stream: dict[str, Any] | None = None
    until: PracticeCriterion | None = None


StartRuleName = Literal["stopped_at_kerb", "operator_go"]
"""How a trial's traffic starts (see :class:`StartSettings`)."""


class StartSettings(StrictModel):
    """How a trial's traffic starts, in real time for a participant on a rig (``bikesim run
    --realtime --rig``).

    rule ``stopped_at_kerb``: once the rider has been at rest (the bicycle's speed below
    ``speed_below`` [m/s]) for ``settle`` [s] without a break; ``operator_go``: when the
    operator gives Go (the terminal's Enter key, a UDP datagram on ``go_port``, or any
    other source of :class:`bikesim.session.control.SessionControl`). Until then the rider,
    the bicycle and the rig run and are recorded, the traffic waits, and the trial's
    designed times count from the moment traffic starts: every vehicle's designed arrival
    is that moment plus the plan's, so the gaps stay exact. Simulated runs, and the
    synthetic rider in real time, meet either rule at once. go_port: a UDP port on every
    address of the machine where any datagram is a Go (None: no UDP trigger)."""

    rule: StartRuleName = "stopped_at_kerb"
    settle: float = Field(1.0, ge=0.0, le=60.0, description="s")
    speed_below: float = Field(0.1, gt=0.0, le=1.0, description="m/s")
    go_port: int | None = Field(None, ge=1, le=65535)


def _start_kind(value: Any) -> str | None:
    if isinstance(value, str):
        return "rule"
    return "settings" if isinstance(value, dict | StartSettings) else None


StartRule = Annotated[
    Annotated[StartRuleName, Tag("rule")] | Annotated[StartSettings, Tag("settings")],
    Discriminator(_start_kind, custom_error_type="start",
                  custom_error_message="must be stopped_at_kerb, operator_go, or a mapping of rule, "
                                       "settle, speed_below and go_port")]
"""``start``: a rule's name, or :class:`StartSettings`."""


class BreakSettings(StrictModel):
    """A break after the block ``after_block`` (by name): ``seconds`` [s] of rest, or
    ``until_go`` (the rest lasts until the operator gives Go); exactly one of them.
    message: what the participant's view shows during the break (left out: a countdown,
    or "Please wait" until Go). Honoured in real time and with ``--pace``; a simulated run
    takes no breaks."""

    after_block: Name
    seconds: float | None = Field(None, gt=0, le=3600, description="s")
    until_go: bool = False
    message: Annotated[str, StringConstraints(max_length=200)] | None = None


class ProtocolSettings(StrictModel):
    """A whole protocol file (or the experiment's inline ``protocol``).

    stream: the stream template, a trial of the experiment file (``lanes``, ``pairs``,
    ``timeout``: :class:`bikesim.protocol.experiment.TrialSettings`) in which any value
    may be ``{factor: NAME}``, replaced by the condition's value of that factor; a block
    may give its own. blocks: :class:`BlockSettings`, run in the listed order unless
    ``block_order`` says otherwise: it orders the test blocks among the places the test
    blocks take (practice blocks keep their places). start: ``stopped_at_kerb`` or
    ``operator_go``, short for a :class:`StartSettings` of that rule, or the mapping
    itself (:meth:`start_settings`). end: :class:`EndRules`. inter_trial_interval [s]: the
    rest between one trial's end and the next one's start, in real time and with
    ``--pace`` (a simulated run does not wait). breaks: :class:`BreakSettings`.
    measures: what the study reports (:data:`MeasureName`).
    bicycle_by_participant: :class:`BicycleRule`, first match wins.
    """

    name: Name | None = None
    description: str = ""
    stream: dict[str, Any] | None = None
    blocks: list[BlockSettings] = Field(min_length=1, max_length=100)
    block_order: Order = OrderSettings()
    # A plain rule stays a plain string (and the resolved file, and so the plan's hash,
    # stay as they were for protocols written before the mapping form).
    start: StartRule = "stopped_at_kerb"
    end: EndRules = EndRules()
    inter_trial_interval: float = Field(0.0, ge=0, le=3600, description="s")
    breaks: list[BreakSettings] = Field(default_factory=list, max_length=100)
    measures: list[MeasureName] = Field(default_factory=lambda: list(DEFAULT_MEASURES), min_length=1,
                                        max_length=len(get_args(MeasureName)))
    bicycle_by_participant: list[BicycleRule] = Field(default_factory=list, max_length=32)

    def start_settings(self) -> StartSettings:
        """``start`` as a :class:`StartSettings` (a plain rule with its defaults)."""
        return self.start if isinstance(self.start, StartSettings) else StartSettings(rule=self.start)


def _protocol_kind(value: Any) -> str | None:
    if isinstance(value, str):
        return "file"
    return "inline" if isinstance(value, dict | ProtocolSettings) else None


ProtocolReference = Annotated[
    Annotated[Annotated[str, StringConstraints(min_length=1)], Tag("file")]
    | Annotated[ProtocolSettings, Tag("inline")],
    Discriminator(_protocol_kind, custom_error_type="protocol",
                  custom_error_message="must be the path of a protocol file (found from the experiment's "
                                       "folder upwards, e.g. protocols/gap-choice-single-lane.yaml) or a "
                                       "protocol mapping")]
"""``protocol``: a protocol file's path, or the protocol itself."""
