"""Each participant's trials from a protocol: blocks, conditions, orders and streams.

For every participant, in the order of the experiment's ``participants`` (its index
``p``): the blocks in their order (test blocks counterbalanced or shuffled by
``block_order``, practice blocks in their places), and within each block the
conditions times the repetitions in the block's order, each trial's stream the
block's template filled in with the condition's values. Trials are numbered from 1
across the blocks; the number names the trial's file and seeds it.

Randomness (DESIGN.md, Randomness): a random block order comes from
``SeedSequence([seed, p], spawn_key=(1,))``, block ``b``'s random order from
``SeedSequence([seed, p], spawn_key=(2, b))`` (``b`` the block's place in the file),
a Latin square's row is ``p`` modulo its rows, and background gaps come from the
trial's own sequence as for listed trials. The same file, seed and participant index
give the same plan on any machine.
"""

from __future__ import annotations

from collections.abc import Mapping, Sequence
from dataclasses import dataclass, replace
from pathlib import Path

from bikesim.foundation.text import plural
from bikesim.protocol.conditions import (
    BlockConditions,
    Condition,
    block_conditions,
    factor_references,
    fill_template,
    format_scalar,
)
from bikesim.protocol.design import (
    Constraint,
    OrderError,
    constrained_order,
    latin_square,
    order_generator,
    order_problem,
    shuffled,
)
from bikesim.protocol.experiment import Experiment, TrialSettings
from bikesim.protocol.planning import TrialPlan, plan_spec, trial_draws
from bikesim.protocol.protocol import BlockSettings, OrderConstraint, OrderSettings, ProtocolSettings
from bikesim.protocol.sites import Site, validate_part
from bikesim.traffic.scenario import Scenario

MAX_TRIALS = 10000
"""The most trials one participant's plan may have."""


@dataclass(frozen=True)
class ProtocolSource:
    """A protocol and where it stands: ``site`` is its own file, or the experiment file at
    ``protocol``; its CSV condition files are found from ``folder`` upwards."""

    settings: ProtocolSettings
    site: Site
    folder: Path


@dataclass(frozen=True)
class ProtocolPlans:
    """The plans of every participant (in the experiment's order), and the protocol as
    resolved: each CSV condition file's rows written into its block, so that the
    resolved experiment (and its hash) holds everything the plans come from."""

    resolved: ProtocolSettings
    participants: tuple[tuple[TrialPlan, ...], ...]
    block_orders: tuple[tuple[int, ...], ...]
    """Each participant's blocks in the order run (their places in the protocol file)."""


@dataclass(frozen=True)
class _Block:
    """A block made ready: its conditions, template and order."""

    index: int
    settings: BlockSettings
    site: Site
    conditions: BlockConditions
    template_site: Site
    constraints: tuple[Constraint, ...]
    specs: tuple[TrialSettings, ...]
    timeout_at: tuple[Site, tuple[str, ...]] | None
    """Where the trials' timeout comes from when the template gives none: the protocol's
    ``end.timeout``."""


def plan_protocol(source: ProtocolSource, experiment: Experiment, scenario: Scenario,
                  limits: dict[str, float]) -> ProtocolPlans:
    """Every participant's trial plans from ``source``; raises :class:`InputError` on the
    first problem, naming the file, line and field (of the protocol, the experiment or a
    CSV file)."""
    protocol, site = source.settings, source.site
    participants = len(experiment.participants)
    seen: dict[str, int] = {}
    for number, block in enumerate(protocol.blocks):
        if block.name in seen:
            raise site.error(f"block {seen[block.name]} has this name already; each block's name "
                             "must be its own", ("blocks", number, "name"), value=block.name)
        seen[block.name] = number
    _check_rest_and_criteria(site, protocol, seen)
    for number, measure in enumerate(protocol.measures):
        if measure in protocol.measures[:number]:
            raise site.error("is listed twice", ("measures", number), value=measure)
    blocks = [_prepare(source, experiment, number) for number in range(len(protocol.blocks))]
    tests = [block.index for block in blocks if block.settings.kind == "test"]
    _check_order(site.at("block_order"), protocol.block_order, len(tests), participants,
                 "test blocks", factors=())
    total = sum(_planned_count(block) for block in blocks)
    if total > MAX_TRIALS:
        raise site.error(f"the protocol has {total} trials per participant; at most {MAX_TRIALS} are "
                         "allowed", ("blocks",), has_value=False)
    shared: dict[tuple[int, int], TrialPlan] = {}
    for ready in blocks:
        # Conditions that draw nothing are planned once, in the file's order, so that the first
        # problem reported does not depend on any participant's random order.
        for condition, (spec, labels) in enumerate(zip(ready.specs, ready.conditions.conditions,
                                                       strict=True)):
            if not trial_draws(spec):
                where = ready.template_site.noted(_note(ready.settings.name, labels))
                shared[(ready.index, condition)] = plan_spec(where, experiment, scenario, limits, spec,
                                                             (), 1, 0, _timeout_at(ready, labels))
    everyone, orders = [], []
    for participant in range(participants):
        order = _block_order(protocol, blocks, tests, experiment.seed, participant)
        orders.append(tuple(order))
        plans: list[TrialPlan] = []
        for block_index in order:
            ready = blocks[block_index]
            sequence = _condition_order(ready, experiment, participant)
            runs: dict[int, int] = {}
            for block_trial, condition in enumerate(sequence, start=1):
                runs[condition] = runs.get(condition, 0) + 1
                number = len(plans) + 1
                spec = ready.specs[condition]
                labels = ready.conditions.conditions[condition]
                key = (block_index, condition)
                if not trial_draws(spec) and key in shared:
                    base = shared[key]
                else:
                    where = ready.template_site.noted(_note(ready.settings.name, labels))
                    base = plan_spec(where, experiment, scenario, limits, spec, (), number, participant,
                                     _timeout_at(ready, labels))
                    if not trial_draws(spec):
                        shared[key] = base
                plans.append(replace(
                    base, index=number, block=ready.settings.name, block_kind=ready.settings.kind,
                    block_index=block_index, block_trial=block_trial, condition=condition,
                    repetition=runs[condition], factors=labels.labels))
        everyone.append(tuple(plans))
    resolved = protocol.model_copy(update={"blocks": [_resolved(ready) for ready in blocks]})
    return ProtocolPlans(resolved, tuple(everyone), tuple(orders))


def _resolved(block: _Block) -> BlockSettings:
    """The block with its CSV condition file's rows written in."""
    settings = block.settings
    if settings.conditions_file is None:
        return settings
    rows = [dict(row) for row in block.conditions.rows or ()]
    return settings.model_copy(update={"conditions_file": None, "conditions": rows})


def _timeout_at(block: _Block, condition: Condition) -> tuple[Site, tuple[str, ...]] | None:
    """Where the timeout of ``condition``'s trials stands when not in the template."""
    if block.timeout_at is None:
        return None
    site, loc = block.timeout_at
    return site.noted(_note(block.settings.name, condition)), loc


def _note(block: str, condition: Condition) -> str:
    return f" (block {block}, condition {condition.describe()})"


def _prepare(source: ProtocolSource, experiment: Experiment, number: int) -> _Block:
    """Block ``number``'s conditions, checked template and order, and each condition's
    trial specification (validated, not yet planned)."""
    protocol = source.settings
    block = protocol.blocks[number]
    site = source.site.at("blocks", number)
    conditions = block_conditions(site, block, source.folder)
    if block.stream is not None:
        template, template_site = block.stream, site.at("stream")
    elif protocol.stream is not None:
        template, template_site = protocol.stream, source.site.at("stream")
    else:
        raise site.error("needs a stream template: give stream in the block or at the top of the "
                         "protocol", (), has_value=False)
    for loc, name in factor_references(template):
        if name not in conditions.factors:
            raise template_site.error(f"unknown factor {name!r}: {conditions.source}",
                                      (*loc, "factor"), value=name)
    _check_order(site.at("order"), block.order, len(conditions.conditions),
                 len(experiment.participants), f"conditions of block {block.name}",
                 factors=conditions.factors)
    constraints = tuple(_constraint(conditions, item) for item in block.order.constraints)
    if block.order.kind == "random" and constraints:
        # Checked before any participant's search, so that such a design fails for every seed.
        problem = order_problem([block.repetitions] * len(conditions.conditions), constraints)
        if problem is not None:
            raise site.error(f"no order of the block's {plural(len(conditions.conditions), 'condition')}"
                             f" × {plural(block.repetitions, 'repetition')} satisfies the "
                             f"constraints: {problem}",
                             ("order", "constraints"), has_value=False)
    specs = []
    timeout_at = None if "timeout" in template else (source.site.at("end"), ("timeout",))
    for condition in conditions.conditions:
        filled = fill_template(template, condition.value_of())
        if isinstance(filled, dict) and "timeout" not in filled:
            filled = {**filled, "timeout": protocol.end.timeout}
        specs.append(validate_part(template_site.noted(_note(block.name, condition)), filled,
                                   TrialSettings))
    return _Block(number, block, site, conditions, template_site, constraints, tuple(specs),
                  timeout_at)


def _constraint(conditions: BlockConditions, item: OrderConstraint) -> Constraint:
    """The constraint on the levels of ``item.factor`` (each level numbered by its first
    condition), or on whole conditions."""
    if item.factor is None:
        return Constraint(tuple(range(len(conditions.conditions))), item.max_run, item.min_distance,
                          tuple((number, f"condition {condition.describe()}")
                                for number, condition in enumerate(conditions.conditions)))
    first: dict[str, int] = {}
    levels = []
    for number, condition in enumerate(conditions.conditions):
        label = dict(condition.labels)[item.factor]
        levels.append(first.setdefault(f"{type(label).__name__}:{label!r}", number))
    names = tuple((number, f"{item.factor}="
                           f"{format_scalar(dict(conditions.conditions[number].labels)[item.factor])}")
                  for number in sorted(set(levels)))
    return Constraint(tuple(levels), item.max_run, item.min_distance, names)


def _check_order(site: Site, order: OrderSettings, count: int, participants: int, what: str,
                 *, factors: tuple[str, ...]) -> None:
    """The order's settings agree with each other, with the factors and with the
    experiment's participants."""
    given = order.model_fields_set
    if order.constraints and order.kind != "random":
        raise site.error(f"constraints restrict a random order, not a {order.kind} one",
                         ("constraints",), has_value=False)
    for name in ("carryover", "allow_incomplete"):
        if name in given and order.kind != "latin_square":
            raise site.error(f"only a latin_square order has {name}, not a {order.kind} one", (name,),
                             value=getattr(order, name))
    for number, constraint in enumerate(order.constraints):
        loc = ("constraints", number)
        if constraint.max_run is None and constraint.min_distance is None:
            raise site.error("a constraint needs max_run or min_distance (or both)", loc,
                             has_value=False)
        if constraint.factor is not None and constraint.factor not in factors:
            known = f"its factors are {', '.join(factors)}" if factors else "it has no factors"
            raise site.error(f"not a factor of the block; {known}", (*loc, "factor"),
                             value=constraint.factor)
    if order.kind == "latin_square":
        if count == 0:
            raise site.error(f"a Latin square needs {what} to order; there are none", ("kind",),
                             value=order.kind)
        rows = len(latin_square(count, carryover=order.carryover))
        if participants % rows and not order.allow_incomplete:
            design = ("Williams (1949) square, balanced for carry-over" if order.carryover
                      else "cyclic Latin square")
            raise site.error(
                f"a {design}, over the {count} {what} has {rows} rows, one per participant, so the "
                f"participants must come in multiples of {rows}; the experiment lists {participants}: "
                f"list a multiple of {rows} participants, or set allow_incomplete: true", ("kind",),
                value=order.kind)


def _check_rest_and_criteria(site: Site, protocol: ProtocolSettings, blocks: dict[str, int]) -> None:
    """Each break follows a block of the protocol and says how long it lasts; a practice
    criterion stands in a practice block that leaves ``repetitions`` to it."""
    known = f"the protocol's blocks are {', '.join(blocks)}"
    for number, rest in enumerate(protocol.breaks):
        if rest.after_block not in blocks:
            raise site.error(f"unknown block; {known}", ("breaks", number, "after_block"),
                             value=rest.after_block)
        if (rest.seconds is None) == (not rest.until_go):
            raise site.error("a break lasts either seconds or until_go: true; give exactly one",
                             ("breaks", number), has_value=False)
    for number, block in enumerate(protocol.blocks):
        if block.until is None:
            continue
        if block.kind != "practice":
            raise site.error("only a practice block ends at a criterion; this block is a test "
                             "block", ("blocks", number, "until"), has_value=False)
        if "repetitions" in block.model_fields_set:
            raise site.error("an adaptive block (until) runs up to until.max_trials trials; leave "
                             "repetitions out", ("blocks", number, "repetitions"),
                             value=block.repetitions)
        if block.until.cleared_in_a_row > block.until.max_trials:
            raise site.error(f"cannot be met within max_trials ({block.until.max_trials})",
                             ("blocks", number, "until", "cleared_in_a_row"),
                             value=block.until.cleared_in_a_row)


def _repetitions(block: _Block) -> int:
    """How often the block's conditions are planned: ``repetitions``, or for an adaptive
    block as often as ``until.max_trials`` needs (the last time cut short)."""
    until, count = block.settings.until, len(block.conditions.conditions)
    return block.settings.repetitions if until is None else -(-until.max_trials // count)


def _planned_count(block: _Block) -> int:
    """How many trials the block plans: all its conditions' repetitions, or an adaptive
    block's ``until.max_trials``."""
    until = block.settings.until
    return len(block.conditions.conditions) * _repetitions(block) if until is None else until.max_trials


def _block_order(protocol: ProtocolSettings, blocks: list[_Block], tests: list[int], seed: int,
                 participant: int) -> list[int]:
    """The participant's blocks in the order run: the test blocks, ordered by
    ``block_order``, in the places test blocks take in the file."""
    kind = protocol.block_order.kind
    if kind == "fixed" or len(tests) < 2:
        ordered = list(tests)
    elif kind == "random":
        ordered = [tests[i] for i in shuffled(range(len(tests)), order_generator(seed, participant))]
    else:
        rows = latin_square(len(tests), carryover=protocol.block_order.carryover)
        ordered = [tests[i] for i in rows[participant % len(rows)]]
    filling = iter(ordered)
    return [next(filling) if block.settings.kind == "test" else block.index for block in blocks]


def _condition_order(block: _Block, experiment: Experiment, participant: int) -> list[int]:
    """The block's conditions, each ``repetitions`` times, in the participant's order (an
    adaptive block's cut at its ``until.max_trials``)."""
    return _ordered(block, experiment, participant)[:_planned_count(block)]


def _ordered(block: _Block, experiment: Experiment, participant: int) -> list[int]:
    order, count = block.settings.order, len(block.conditions.conditions)
    repetitions = _repetitions(block)
    if order.kind == "fixed":
        return [condition for _ in range(repetitions) for condition in range(count)]
    if order.kind == "latin_square":
        rows = latin_square(count, carryover=order.carryover)
        return list(rows[participant % len(rows)]) * repetitions
    rng = order_generator(experiment.seed, participant, block.index)
    if not block.constraints:
        return shuffled([condition for _ in range(repetitions) for condition in range(count)], rng)
    try:
        return constrained_order([repetitions] * count, block.constraints, rng)
    except OrderError as exc:
        raise block.site.error(f"{exc} (for participant {experiment.participants[participant]})",
                               ("order", "constraints"), has_value=False) from None


def practice_left(protocol: ProtocolSettings | None, plans: Sequence[TrialPlan],
                  outcomes: Mapping[int, str]) -> dict[int, int]:
    """The trials that adaptive practice blocks' met criteria leave unrun, each with the
    trial that met its block's criterion, from ``outcomes``: each finished trial's outcome
    by trial number.

    A block's trials are walked in the plan's order: ``cleared`` adds one to the run of
    cleared trials, any other outcome (timeout, collision, a batch trial's error) starts it
    again at 0; a trial without an outcome yet, or aborted (it will run again), stops the
    walk. Once the run reaches ``until.cleared_in_a_row``, the block's later trials are
    left."""
    if protocol is None:
        return {}
    left: dict[int, int] = {}
    for block in protocol.blocks:
        if block.until is None:
            continue
        trials = [plan.index for plan in plans if plan.block == block.name]
        run = 0
        for number, index in enumerate(trials):
            outcome = outcomes.get(index)
            if outcome is None or outcome == "aborted":
                break
            run = run + 1 if outcome == "cleared" else 0
            if run >= block.until.cleared_in_a_row:
                left.update((later, index) for later in trials[number + 1:])
                break
    return left
