"""Planning a trial's streams: every lane's designed gaps, vehicles and pairs, checked.

From a trial's stream specification (an entry of the experiment file's ``trials``, or a
protocol's stream template filled in with a condition's values) to the plain
per-lane :class:`~bikesim.foundation.streams.StreamDesign` the exact-arrival machinery
runs: listed gaps, embedded targets, background gaps drawn from the participant's
seed, per-vehicle types and speeds, and aligned or rolling pairs. Every error is an
:class:`~bikesim.errors.InputError` pointing at the file, line and field.
"""

from __future__ import annotations

import json
import math
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, replace
from typing import Any, Literal

import numpy as np

from bikesim.foundation.geometry import LaneCrossing
from bikesim.foundation.streams import (
    OVERLAP_VIEW,
    VEHICLE_TYPES,
    BackgroundDesign,
    PairLink,
    SegmentDesign,
    StreamDesign,
    TargetDesign,
    VehicleDesign,
    VehicleTypeName,
    first_overlap,
)
from bikesim.foundation.text import one_based, plural
from bikesim.foundation.yamlio import Loc, YamlDocument
from bikesim.protocol.experiment import (
    BackgroundSettings,
    Experiment,
    LaneStream,
    StreamSegment,
    TrialSettings,
    VehicleSettings,
)
from bikesim.protocol.sites import ErrorSite
from bikesim.sim.clock import seconds_to_ns
from bikesim.traffic.scenario import Scenario

FactorLevel = bool | int | float | str
"""A factor's level label in a plan."""

PLAN_COLUMNS = ("block", "block_kind", "block_index", "block_trial", "condition", "repetition")
"""Where a trial comes from in its protocol (:meth:`TrialPlan.record`), as a results table's
columns; each factor's level is a ``factor.<name>`` column beside them."""


@dataclass(frozen=True)
class TrialPlan:
    """One trial to run: its 1-based index (the trial number of the participant's plan, which
    names its file and seeds it), the lane streams in crossing order, timeout [s].

    participant_index: the participant whose seed drew the plan's background gaps, or
    None when the plan draws nothing and is the same for every participant.

    Where it comes from: ``block`` (its name; ``trials`` for an experiment's listed
    trials), ``block_kind`` (``practice`` or ``test``), ``block_index`` (the block's place
    in the protocol file, from 0), ``block_trial`` (the trial's number within the block,
    from 1), ``condition`` (the condition's place in the block's conditions, from 0; a
    listed trial's own place), ``repetition`` (which time this condition runs in the
    block, from 1) and ``factors`` (each factor's level label).
    """

    index: int
    designs: tuple[StreamDesign, ...]
    timeout: float
    participant_index: int | None = None
    block: str = "trials"
    block_kind: Literal["practice", "test"] = "test"
    block_index: int = 0
    block_trial: int = 0
    condition: int = 0
    repetition: int = 1
    factors: tuple[tuple[str, FactorLevel], ...] = ()

    def conditions(self) -> dict[str, object]:
        """Every designed value, by lane: what the trial file's metadata and the session log hold.

        ``vehicles`` lists every vehicle's type, size and speed when they differ from the
        lane's declared vehicle (empty when all are alike); ``segments`` how the gaps were
        designed (empty when listed as ``gaps``); ``pairs`` the lane's pair designs.
        """
        return {design.lane: _conditions(design) for design in self.designs}

    def record(self) -> dict[str, Any]:
        """The whole plan of this trial as plain data: where it comes from in the protocol,
        its factor levels, timeout [s] and every lane's :meth:`conditions`."""
        return {"trial": self.index, "block": self.block, "block_kind": self.block_kind,
                "block_index": self.block_index, "block_trial": self.block_trial,
                "condition": self.condition, "repetition": self.repetition,
                "factors": dict(self.factors), "timeout": self.timeout, "lanes": self.conditions()}

    def metadata(self) -> dict[str, str]:
        """Where the trial comes from (:data:`PLAN_COLUMNS`, and ``factors``: each factor's
        level as a JSON object) as the trial file's metadata strings
        (:func:`plan_columns` reads them back)."""
        record = self.record()
        return {**{key: str(record[key]) for key in PLAN_COLUMNS},
                "factors": json.dumps(dict(self.factors))}


def plan_columns(metadata: Mapping[str, str]) -> dict[str, Any]:
    """A trial file's :meth:`TrialPlan.metadata` as results columns: :data:`PLAN_COLUMNS`
    (integers where the plan has them) and ``factor.<name>`` per factor; None for what a
    file written before trial files recorded their plan does not say."""
    columns: dict[str, Any] = {}
    for key in PLAN_COLUMNS:
        value = metadata.get(key)
        numeric = key not in ("block", "block_kind")
        columns[key] = (int(value) if value is not None and numeric and value.lstrip("-").isdigit()
                        else None if numeric else value)
    factors = json.loads(metadata.get("factors") or "{}")
    if isinstance(factors, dict):
        columns.update({f"factor.{name}": level for name, level in factors.items()})
    return columns


def _conditions(design: StreamDesign) -> dict[str, object]:
    segments = []
    for segment in design.segments:
        entry: dict[str, Any] = {"kind": segment.kind, "start": segment.start, "count": segment.count}
        if segment.target is not None:
            entry.update(asdict(segment.target), target_gap=segment.target_gap)
        if segment.background is not None:
            entry.update(asdict(segment.background))
            entry["values"] = list(segment.background.values)
        segments.append(entry)
    return {"lag": design.lag, "gaps": list(design.gaps), "speed": design.speed,
            "vehicle": design.vehicle_type, "vehicle_length": design.length,
            "vehicle_width": design.width, "gap_definition": design.gap_definition,
            "vehicles": [asdict(vehicle) for vehicle in design.vehicles],
            "segments": segments, "pairs": [asdict(pair) for pair in design.pairs]}


STREAM_SPAWN_KEY = 0
"""The child of a trial's seed sequence from which its lanes' background gaps are drawn."""


def stream_generator(experiment_seed: int, participant_index: int, trial_number: int,
                     lane_index: int) -> np.random.Generator:
    """The generator of one lane's background gaps (see :class:`BackgroundSettings`).

    It is the ``lane_index``-th child of child :data:`STREAM_SPAWN_KEY` of the trial's
    ``SeedSequence([experiment_seed, participant_index, trial_number])``
    (``session.trial.trial_seed``), so the plan is reproducible from those three numbers
    and never shifts the trial generator's own draws. ``trial_number`` counts from 1,
    ``lane_index`` is the lane's place in crossing order.
    """
    return np.random.default_rng(np.random.SeedSequence(
        [experiment_seed, participant_index, trial_number],
        spawn_key=(STREAM_SPAWN_KEY, lane_index)))


def draw_background(rng: np.random.Generator, spec: BackgroundDesign) -> list[float]:
    """``spec.count`` gaps [s], each from one uniform variate of ``rng``, rounded up to 1 ms.

    Only the generator's uniform doubles are used, with closed-form transforms
    (inverse transform sampling), so the gaps do not depend on how a numpy version
    implements its distributions.
    """
    uniforms = rng.random(spec.count)
    if spec.distribution == "choice":
        values = spec.values
        return [values[min(int(u * len(values)), len(values) - 1)] for u in uniforms]
    if spec.minimum is None or spec.mean is None:
        raise ValueError("a shifted exponential needs its minimum and mean")
    scale = spec.mean - spec.minimum
    return [math.ceil((spec.minimum - scale * math.log1p(-float(u))) * 1000.0) / 1000.0
            for u in uniforms]


_LANE, _SEGMENT, _ENTRY = 0, 1, 2  # how specific a vehicle setting is


@dataclass
class _Source:
    """Where a designed value comes from in the file, for error messages."""

    loc: tuple[int | str, ...]
    value: object
    rank: int = _LANE


@dataclass
class _LaneDraft:
    """A lane's stream before its lag is known."""

    crossing: LaneCrossing
    stream: LaneStream
    loc: tuple[int | str, ...]
    gaps: list[float] = field(default_factory=list)
    gap_sources: list[_Source] = field(default_factory=list)
    lowest: list[float] = field(default_factory=list)
    lowest_sources: list[_Source] = field(default_factory=list)
    segments: list[SegmentDesign] = field(default_factory=list)
    segment_of_vehicle: dict[int, int] = field(default_factory=dict)
    fleet: list[VehicleDesign] = field(default_factory=list)
    speed_sources: list[_Source] = field(default_factory=list)
    type_sources: list[_Source] = field(default_factory=list)
    drawn: bool = False


def trial_draws(spec: TrialSettings) -> bool:
    """Whether the trial draws background gaps (and so differs between participants and trials)."""
    return any(segment.background is not None
               for stream in spec.lanes.values() for segment in stream.segments)


def plan_trials(document: YamlDocument, experiment: Experiment, scenario: Scenario,
                limits: dict[str, float]) -> tuple[tuple[TrialPlan, ...], ...]:
    """Every participant's plans of the experiment's listed ``trials`` (one fixed block); a
    trial without drawn gaps is planned once for all."""
    trials = experiment.trials or []
    shared: dict[int, TrialPlan] = {}
    plans = []
    for participant_index in range(len(experiment.participants)):
        mine = []
        for index, spec in enumerate(trials):
            if not trial_draws(spec) and index in shared:
                mine.append(shared[index])
                continue
            plan = replace(plan_spec(document, experiment, scenario, limits, spec, ("trials", index),
                                     index + 1, participant_index),
                           block_trial=index + 1, condition=index)
            if plan.participant_index is None:
                shared[index] = plan
            mine.append(plan)
        plans.append(tuple(mine))
    return tuple(plans)


def plan_spec(site: ErrorSite, experiment: Experiment, scenario: Scenario, limits: dict[str, float],
              spec: TrialSettings, base: tuple[int | str, ...], trial_number: int,
              participant_index: int = 0, timeout_at: tuple[ErrorSite, Loc] | None = None) -> TrialPlan:
    """The checked plan of one trial's stream specification ``spec``, which stands at ``base``
    of ``site``; trial ``trial_number`` (from 1) of participant ``participant_index``, whose
    seed draws any background gaps. ``timeout_at``: where the timeout comes from, when not
    from ``spec`` (a protocol's ``end.timeout``)."""
    known = [crossing.name for crossing in scenario.crossings]
    for lane in spec.lanes:
        if lane not in known:
            raise site.error(f"no such lane in scenario {scenario.name}; its lanes are "
                             f"{', '.join(known)}", (*base, "lanes", lane), value=lane)
    missing = [lane for lane in known if lane not in spec.lanes]
    if missing:
        raise site.error(f"every lane of scenario {scenario.name} needs a stream; missing: "
                         f"{', '.join(missing)}", (*base, "lanes"), has_value=False)
    drawn = trial_draws(spec)
    # Problems that only some draws show say whose draws they were.
    whose = (f" (with the gaps drawn for participant {experiment.participants[participant_index]})"
             if drawn else "")
    drafts = {}
    for crossing in scenario.crossings:
        draft = _LaneDraft(crossing, spec.lanes[crossing.name], (*base, "lanes", crossing.name))
        rng = stream_generator(experiment.seed, participant_index, trial_number, crossing.index)
        _draft_gaps(site, draft, rng)
        _draft_vehicles(site, draft)
        _check_speeds(site, experiment, draft, limits[crossing.name])
        drafts[crossing.name] = draft
    pairs = _check_pairs(site, scenario, spec, base, drafts)
    far_of = {pair.far: (number, pair) for number, pair in enumerate(pairs)}
    designs: dict[str, StreamDesign] = {}
    lag_sources: dict[str, _Source] = {}
    for crossing in scenario.crossings:
        draft = drafts[crossing.name]
        lag_loc = (*draft.loc, "lag")
        links: list[PairLink] = []
        if crossing.name in far_of:
            number, pair = far_of[crossing.name]
            if draft.stream.lag is not None:
                raise site.error(f"set by pair {number} of this trial ({pair.kind}); leave it out",
                                 lag_loc, value=draft.stream.lag)
            lag = _paired_lag(site, designs[pair.near], _design(draft, 0.0, ()), pair,
                              (*base, "pairs", number), whose)
            lag_sources[crossing.name] = _Source((*base, "pairs", number), None)
        elif draft.stream.lag is None:
            raise site.error("required field is missing (only the far lane of a pair leaves "
                             "it out)", lag_loc, has_value=False)
        else:
            lag = draft.stream.lag
            lag_sources[crossing.name] = _Source(lag_loc, lag)
        for pair in pairs:
            if crossing.name in (pair.near, pair.far):
                role: Literal["near", "far"] = "near" if crossing.name == pair.near else "far"
                links.append(PairLink(
                    kind=pair.kind, role=role, gap=pair.near_gap if role == "near" else pair.far_gap,
                    partner=pair.far if role == "near" else pair.near,
                    partner_gap=pair.far_gap if role == "near" else pair.near_gap,
                    offset=pair.offset))
        design = _design(draft, lag, tuple(links))
        _check_overlap(site, draft, design, whose)
        designs[crossing.name] = design
    _check_observable(site, experiment, [designs[crossing.name] for crossing in scenario.crossings],
                      drafts, lag_sources, spec.timeout, timeout_at or (site, (*base, "timeout")), whose)
    return TrialPlan(trial_number, tuple(designs[crossing.name] for crossing in scenario.crossings),
                     spec.timeout, participant_index if drawn else None)


def _design(draft: _LaneDraft, lag: float, pairs: tuple[PairLink, ...]) -> StreamDesign:
    stream = draft.stream
    declared = VEHICLE_TYPES[stream.vehicle]
    length = stream.vehicle_length if stream.vehicle_length is not None else declared.length
    width = stream.vehicle_width if stream.vehicle_width is not None else declared.width
    alike = VehicleDesign(stream.vehicle, length, width, stream.speed)
    # A stream of identical vehicles keeps the simple form, as before per-vehicle designs.
    fleet = () if all(vehicle == alike for vehicle in draft.fleet) else tuple(draft.fleet)
    return StreamDesign(
        lane=draft.crossing.name, lag=lag, gaps=tuple(draft.gaps), speed=stream.speed,
        vehicle_type=stream.vehicle, length=length, width=width,
        gap_definition=stream.gap_definition, vehicles=fleet, segments=tuple(draft.segments),
        pairs=pairs)


MAX_GAPS = 1000
"""The most gaps one lane's stream may have."""


def _draft_gaps(document: ErrorSite, draft: _LaneDraft, rng: np.random.Generator) -> None:
    """The lane's gaps and where each comes from, drawing background gaps from ``rng``."""
    stream = draft.stream
    if stream.segments and "gaps" in stream.model_fields_set:
        raise document.error("give the stream after the lag either as gaps or as segments, not both",
                             (*draft.loc, "segments"), has_value=False)
    if not stream.segments:
        for number, gap in enumerate(stream.gaps):
            source = _Source((*draft.loc, "gaps", number), gap)
            draft.gaps.append(gap)
            draft.gap_sources.append(source)
            draft.lowest.append(gap)
            draft.lowest_sources.append(source)
        return
    for number, segment in enumerate(stream.segments):
        loc = (*draft.loc, "segments", number)
        given = [name for name in ("gaps", "target", "background") if getattr(segment, name) is not None]
        if len(given) != 1:
            what = "has none" if not given else f"has {' and '.join(given)}"
            raise document.error(f"a segment is exactly one of gaps, target or background; this one "
                                 f"{what}", loc, has_value=False)
        start = len(draft.gaps)
        if segment.gaps is not None:
            for item, gap in enumerate(segment.gaps):
                _add_gap(draft, gap, _Source((*loc, "gaps", item), gap))
            draft.segments.append(SegmentDesign("gaps", start, len(segment.gaps)))
        elif segment.target is not None:
            target = segment.target
            if target.filler >= target.gap:
                raise document.error(f"filler gaps must be shorter than the target gap of {target.gap:g} s, "
                                     f"so that only the target can be taken", (*loc, "target", "filler"),
                                     value=target.filler)
            filler = _Source((*loc, "target", "filler"), target.filler)
            for _ in range(target.before):
                _add_gap(draft, target.filler, filler)
            _add_gap(draft, target.gap, _Source((*loc, "target", "gap"), target.gap))
            for _ in range(target.after):
                _add_gap(draft, target.filler, filler)
            draft.segments.append(SegmentDesign(
                "target", start, target.before + 1 + target.after,
                target=TargetDesign(target.gap, target.filler, target.before, target.after)))
        elif segment.background is not None:
            background = _background(document, segment.background, (*loc, "background"))
            # The smallest gap the distribution can draw, and the setting that allows it.
            if background.distribution == "choice":
                lowest = min(background.values)
                bound = _Source((*loc, "background", "values"), list(background.values))
            else:
                lowest = float(background.minimum or 0.0)
                bound = _Source((*loc, "background", "minimum"), lowest)
            for gap in draw_background(rng, background):
                _add_gap(draft, gap, _Source((*loc, "background"), gap),
                         lowest=lowest, lowest_source=bound)
            draft.segments.append(SegmentDesign("background", start, background.count,
                                                background=background))
            draft.drawn = True
        for vehicle in range(start + 1, len(draft.gaps) + 1):
            draft.segment_of_vehicle[vehicle] = number
        if len(draft.gaps) > MAX_GAPS:
            raise document.error(f"the stream would have {len(draft.gaps)} gaps; at most {MAX_GAPS} "
                                 f"are allowed", (*draft.loc, "segments"), has_value=False)


def _add_gap(draft: _LaneDraft, gap: float, source: _Source, *, lowest: float | None = None,
             lowest_source: _Source | None = None) -> None:
    draft.gaps.append(gap)
    draft.gap_sources.append(source)
    draft.lowest.append(gap if lowest is None else lowest)
    draft.lowest_sources.append(source if lowest_source is None else lowest_source)


def _background(document: ErrorSite, spec: BackgroundSettings,
                loc: tuple[int | str, ...]) -> BackgroundDesign:
    """The checked parameters of a background segment."""
    needs = {"shifted_exponential": ("minimum", "mean"), "choice": ("values",)}[spec.distribution]
    for name in ("minimum", "mean", "values"):
        given = getattr(spec, name)
        if name in needs and given is None:
            raise document.error(f"required field is missing: distribution {spec.distribution} needs "
                                 f"{' and '.join(needs)}", (*loc, name), has_value=False)
        if name not in needs and given is not None:
            raise document.error(f"not used by distribution {spec.distribution}; it takes count and "
                                 f"{' and '.join(needs)}", (*loc, name), value=given)
    minimum, mean = spec.minimum or 0.0, spec.mean or 0.0  # both given unless the choice
    if spec.distribution == "choice":
        return BackgroundDesign("choice", spec.count, values=tuple(spec.values or ()))
    if minimum >= mean:
        raise document.error(f"must be less than the mean {mean:g} s: the gaps are the minimum "
                             f"plus an exponential whose mean is mean − minimum",
                             (*loc, "minimum"), value=minimum)
    return BackgroundDesign("shifted_exponential", spec.count, minimum=minimum, mean=mean)


def _draft_vehicles(document: ErrorSite, draft: _LaneDraft) -> None:
    """Every vehicle's type, size and speed: its entry, else its segment, else the lane."""
    stream = draft.stream
    count = len(draft.gaps) + 1
    entries = stream.vehicles
    if entries is not None and len(entries) != count:
        raise document.error(f"has {plural(len(entries), 'entry', 'entries')} but the stream has "
                             f"{plural(count, 'vehicle')} (the first arriving at the lag, then one "
                             f"closing each of its {plural(len(draft.gaps), 'gap')})",
                             (*draft.loc, "vehicles"), has_value=False)
    for number in range(count):
        levels: list[tuple[tuple[int | str, ...], int, VehicleSettings | StreamSegment | LaneStream]] = [
            (draft.loc, _LANE, stream)]
        segment = draft.segment_of_vehicle.get(number)
        if segment is not None:
            levels.append(((*draft.loc, "segments", segment), _SEGMENT, stream.segments[segment]))
        if entries is not None:
            levels.append(((*draft.loc, "vehicles", number), _ENTRY, entries[number]))
        name: VehicleTypeName = stream.vehicle
        length = width = speed = 0.0
        speed_source = type_source = _Source(draft.loc, None)
        for loc, rank, level in levels:
            if level.vehicle is not None:
                name = level.vehicle
                length, width = VEHICLE_TYPES[name].length, VEHICLE_TYPES[name].width
                type_source = _Source((*loc, "vehicle"), name, rank)
            if level.vehicle_length is not None:
                length = level.vehicle_length
            if level.vehicle_width is not None:
                width = level.vehicle_width
            if level.speed is not None:
                speed = level.speed
                speed_source = _Source((*loc, "speed"), speed, rank)
        draft.fleet.append(VehicleDesign(name, length, width, speed))
        draft.speed_sources.append(speed_source)
        draft.type_sources.append(type_source)


def _check_speeds(document: ErrorSite, experiment: Experiment, draft: _LaneDraft,
                  limit: float) -> None:
    """Every vehicle within its type's top speed and the lane's limit, and long enough in view."""
    lane = draft.crossing.name
    for index, (vehicle, speed_source, type_source) in enumerate(zip(
            draft.fleet, draft.speed_sources, draft.type_sources, strict=True)):
        top = VEHICLE_TYPES[vehicle.vehicle_type].max_speed
        if vehicle.speed > top:
            # Point at whichever setting the file made more specifically: that one broke it.
            source = type_source if type_source.rank > speed_source.rank else speed_source
            raise document.error(
                f"vehicle {one_based(index)}, a {vehicle.vehicle_type}, would drive at "
                f"{vehicle.speed:g} m/s: allowed at most {top:.2f} m/s ({top * 3.6:.0f} km/h, "
                f"SUMO's default top speed for a {vehicle.vehicle_type})", source.loc,
                value=source.value)
        if vehicle.speed > limit:
            raise document.error(
                f"vehicle {one_based(index)} would drive at {vehicle.speed:g} m/s, above the speed "
                f"limit of lane {lane}: allowed at most {limit:g} m/s (the limit in the scenario's "
                f"network)",
                speed_source.loc, value=vehicle.speed)
    fastest = max(range(len(draft.fleet)), key=lambda number: draft.fleet[number].speed)
    speed = draft.fleet[fastest].speed
    in_view = draft.crossing.conflict_lane_pos / speed
    if in_view < experiment.rider.critical_gap:
        # The rider judges the vehicles it can see; one still beyond the start
        # of the road would make a too-short gap look long enough.
        raise document.error(
            f"at this speed a vehicle is in view for only {in_view:.2f} s before it reaches "
            f"the rider ({draft.crossing.conflict_lane_pos:.0f} m of road), less than the rider's "
            f"critical gap of {experiment.rider.critical_gap:g} s",
            draft.speed_sources[fastest].loc, value=speed)


@dataclass(frozen=True)
class _Pair:
    """A checked pair design with both gap indices resolved."""

    kind: Literal["aligned", "rolling"]
    near: str
    far: str
    near_gap: int
    far_gap: int
    offset: float


def _check_pairs(document: ErrorSite, scenario: Scenario, spec: TrialSettings,
                 base: tuple[int | str, ...], drafts: dict[str, _LaneDraft]) -> list[_Pair]:
    order = [crossing.name for crossing in scenario.crossings]
    pairs: list[_Pair] = []
    far_lanes: dict[str, int] = {}
    for number, pair in enumerate(spec.pairs):
        loc = (*base, "pairs", number)
        for side in ("near", "far"):
            lane = getattr(pair, side)
            if lane not in drafts:
                raise document.error(f"no such lane in scenario {scenario.name}; its lanes are "
                                     f"{', '.join(order)}", (*loc, side), value=lane)
        if order.index(pair.far) <= order.index(pair.near):
            raise document.error(f"must be a lane the rider crosses after lane {pair.near}; the "
                                 f"crossing order is {', '.join(order)}", (*loc, "far"), value=pair.far)
        if pair.far in far_lanes:
            raise document.error(f"lane {pair.far} is already the far lane of pair {far_lanes[pair.far]}; "
                                 f"only one pair can set a lane's lag", (*loc, "far"), value=pair.far)
        far_lanes[pair.far] = number
        if pair.kind == "aligned" and pair.offset not in (None, 0.0):
            raise document.error("an aligned pair opens both gaps together; leave the offset out, or "
                                 "make the pair rolling", (*loc, "offset"), value=pair.offset)
        if pair.kind == "rolling" and not pair.offset:
            raise document.error("a rolling pair needs the offset [s] by which the far lane's gap opens "
                                 "later; allowed: more than 0", (*loc, "offset"),
                                 value=pair.offset, has_value=pair.offset is not None)
        gaps = {side: _pair_gap(document, drafts[getattr(pair, side)], getattr(pair, f"{side}_gap"),
                                (*loc, f"{side}_gap"))
                for side in ("near", "far")}
        pairs.append(_Pair(pair.kind, pair.near, pair.far, gaps["near"], gaps["far"],
                           pair.offset or 0.0))
    return pairs


def _pair_gap(document: ErrorSite, draft: _LaneDraft, given: int | None,
              loc: tuple[int | str, ...]) -> int:
    lane, count = draft.crossing.name, len(draft.gaps)
    if given is not None:
        if given >= count:
            # The pairing fields count a lane's gaps from 0 (gap 1 of the tables is 0 here).
            numbered = (f"so it may be from 0 (its gap 1) to {count - 1} (its gap {count})" if count
                        else "so it has none to pair")
            raise document.error(f"lane {lane} has {plural(count, 'gap')}, {numbered}", loc,
                                 value=given)
        return given
    targets = [segment.target_gap for segment in draft.segments if segment.target_gap is not None]
    if len(targets) != 1:
        have = "no target segment" if not targets else f"{len(targets)} target segments"
        raise document.error(f"required field is missing: lane {lane} has {have}, so say which of its "
                             f"gaps (from 0) the pair uses", loc, has_value=False)
    return targets[0]


def _paired_lag(document: ErrorSite, near: StreamDesign, far: StreamDesign, pair: _Pair,
                loc: tuple[int | str, ...], whose: str) -> float:
    """The far lane's lag that opens its gap ``pair.offset`` after the near lane's.

    A gap opens when its lead vehicle's rear leaves the conflict point.
    """
    near_opens = near.passes()[pair.near_gap]
    far_opens = far.passes()[pair.far_gap]  # ``far`` was built with lag 0
    lag = near_opens + pair.offset - far_opens
    if lag < 0:
        if lag > -1e-9:
            return 0.0  # the same stream in both lanes: rounding, not a design problem
        raise document.error(
            f"lane {pair.far} would have to start {-lag:.3f} s before the trial: its gap "
            f"{pair.far_gap} opens {far_opens:.3f} s after its first vehicle arrives, but lane "
            f"{pair.near}'s gap {pair.near_gap} opens at {near_opens:.3f} s"
            + (f" (+ offset {pair.offset:g} s)" if pair.offset else "")
            + f"; lengthen lane {pair.near}'s lag or shorten lane {pair.far}'s stream before "
            f"gap {pair.far_gap}{whose}", loc, has_value=False)
    return lag


def _check_overlap(document: ErrorSite, draft: _LaneDraft, design: StreamDesign, whose: str) -> None:
    """No vehicle touches the one ahead, for the smallest gaps any draw can give and as drawn."""
    conflict = draft.crossing.conflict_lane_pos
    candidates = [(design, draft.gap_sources)]
    if draft.drawn:
        # Checked first so that a distribution that can overlap fails for every seed.
        candidates.insert(0, (replace(design, gaps=tuple(draft.lowest)), draft.lowest_sources))
    for candidate, sources in candidates:
        overlap = first_overlap(candidate, conflict)
        if overlap is None:
            continue
        source = sources[overlap.follower - 1]
        drawn = source.loc[-1] in ("background", "minimum", "values")
        suffix = ("" if not drawn else whose if candidate is design
                  else " (the smallest the distribution can draw)")
        fleet = candidate.fleet()
        follower, leader = fleet[overlap.follower], fleet[overlap.follower - 1]
        kind = "gap" if design.gap_definition == "rear_to_front" else "headway"
        them = (f"vehicle {one_based(overlap.follower)} ({follower.vehicle_type} at {follower.speed:g} m/s)",
                f"vehicle {one_based(overlap.follower - 1)} ({leader.vehicle_type}, {leader.length:g} m at "
                f"{leader.speed:g} m/s)")
        if overlap.where == "conflict":
            how = f"{them[0]} is too close behind {them[1]}"
        elif overlap.where == "downstream":
            how = (f"{them[0]} catches up with {them[1]} before its rear is {OVERLAP_VIEW:g} m past "
                   f"the conflict point")
        else:
            how = (f"{them[0]} is inserted {overlap.inserted:.1f} m before the conflict point, where "
                   f"the faster {them[1]} has not yet passed")
        raise document.error(f"vehicles would overlap: {how}, after a {kind} of {overlap.gap:g} s"
                             f"{suffix}; allowed: a {kind} of more than {overlap.minimum:.3f} s",
                             source.loc, value=source.value)


def _check_observable(site: ErrorSite, experiment: Experiment, designs: list[StreamDesign],
                      drafts: dict[str, _LaneDraft], lag_sources: dict[str, _Source], timeout: float,
                      timeout_at: tuple[ErrorSite, Loc], whose: str) -> None:
    """Every designed vehicle has passed its conflict point, as the traffic sees it, by the
    trial's timeout.

    Every vehicle enters the summary's measures: the first one's arrival is the achieved
    lag, each other one's arrival closes an achieved gap, and each one's pass opens the
    next gap (or, for the last, the open end a rider may take). A vehicle that has not
    passed when the trial ends cannot be presented to the rider, and its measures would
    be missing from the trial, so such a design is refused, with the timeout it needs.
    An arrival or pass is seen at the first SUMO step at or after it (the traffic reads
    positions only then), so that step must lie within the timeout; this also makes a
    timeout of less than one step, in which no traffic is seen at all, impossible.
    """
    step_ns = seconds_to_ns(experiment.traffic.step_length)
    timeout_ns = seconds_to_ns(timeout)

    def seen_ns(passed: float) -> int:
        return -(-seconds_to_ns(passed) // step_ns) * step_ns  # the first step at or after it

    needed_ns = max(seen_ns(max(design.passes())) for design in designs)
    if needed_ns <= timeout_ns:
        return
    needed = f"{needed_ns / 1e9:.3f}".rstrip("0").rstrip(".")
    if timeout_ns < step_ns:
        # No design fits in less than a step; the timeout, not the stream, is what is wrong.
        timeout_site, timeout_loc = timeout_at
        raise timeout_site.error(f"shorter than one SUMO step (traffic.step_length "
                                 f"{experiment.traffic.step_length:g} s), in which no traffic is seen; "
                                 f"allowed: at least {needed} s, by when every vehicle of the trial has "
                                 f"passed its conflict point{whose}", timeout_loc, value=timeout)
    for design in designs:
        for number, passed in enumerate(design.passes()):
            if seen_ns(passed) <= timeout_ns:
                continue
            # The vehicle's own setting: the lag for the first vehicle, else the gap it closes.
            source = lag_sources[design.lane] if number == 0 else drafts[design.lane].gap_sources[number - 1]
            role = "ends the lag" if number == 0 else f"closes gap {number}"
            raise site.error(
                f"vehicle {number + 1} of lane {design.lane}, which {role}, passes its conflict point "
                f"{passed:.3f} s after the trial starts, after the trial's timeout of {timeout:g} s, so "
                f"it could never be observed; allowed: every vehicle past its conflict point within "
                f"the timeout: a timeout of at least {needed} s, or a shorter stream{whose}",
                source.loc, value=source.value, has_value=source.value is not None)
