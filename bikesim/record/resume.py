"""Resuming a participant's session after a crash, a kill or Ctrl-C.

A participant's trials live in one session folder: the participant's own folder
(``runs/<experiment>/<participant>/``) holds the first session, and ``session-N/``
inside it the N-th, started with ``bikesim run --new-session``. Each session folder
has its own ``session.jsonl``, whose first record, ``session_start``, names the plan
hash (:func:`plan_sha256`). The latest session is the current one.

Run again, ``bikesim run`` refuses a plan whose hash differs from the current
session's (:func:`describe_change` says what changed), and otherwise decides,
trial by trial, from the folder and the log (:func:`decide`):

- *done*: ``trial-NNN.mcap`` is there and the log's last record of the trial is its
  ``trial_end``, with an outcome other than ``aborted``. It is skipped.
- *adopted*: ``trial-NNN.mcap`` is there, complete and of this trial (index,
  participant, conditions, experiment hash), with an outcome other than ``aborted``,
  but the run stopped between finishing the file and logging its end. Its
  ``trial_end`` is logged now: a participant never rides a completed trial twice.
  So is a ``trial-NNN.mcap.partial`` the writer finished (the run stopped after its
  last byte and before its rename; see :func:`bikesim.record.recover.written_to_the_end`)
  that is complete and of this trial in the same sense, and not ``aborted``: its name is
  completed first, by renaming it to ``trial-NNN.mcap``.
- *run again*: the trial was in flight (a ``trial_start`` with no later end, or a
  ``.partial`` file the writer did not finish) or it ended ``aborted`` (an exception, or
  Ctrl-C). Its files are kept under new names, ``trial-NNN.mcap.partial.failed-N`` for
  the partial file and ``trial-NNN.mcap.failed-N`` for an aborted finished one (N = 1,
  2, ... per trial, never reused), a ``trial_failed`` record names them, and the trial
  runs again under its own number.
- *skipped*: the log's last record of the trial is its ``trial_skipped`` (an adaptive
  practice block met its criterion before it) and no file of it exists. It stays unrun.
- *to run*: nothing of it exists yet.

Everything is decided before anything is written, so a refusal leaves the folder
as it was. Files are only ever renamed, by hard link then unlink (or a rename that
first checks the target is free), so no trial file is replaced or deleted.
"""

from __future__ import annotations

import dataclasses
import hashlib
import os
import re
import sys
from collections.abc import Mapping, Sequence
from dataclasses import dataclass, field
from functools import cached_property
from pathlib import Path
from typing import Any, Literal

import orjson

from bikesim.errors import BikesimError, InputError
from bikesim.foundation.text import plural
from bikesim.record.session import SessionLog, fsync_folder, move_without_overwriting, read_session_log

LOG_NAME = "session.jsonl"
SESSION_PREFIX = "session-"
_TRIAL_FILE = re.compile(r"trial-(\d+)\.mcap(\.partial)?(?:\.failed-(\d+))?")


def canonical_json(value: Any) -> bytes:
    """JSON with sorted keys and no spaces; orjson writes floats in their shortest exact
    form, so a value read back from the log gives the same bytes again."""
    return orjson.dumps(value, option=orjson.OPT_SORT_KEYS)


def plan_sha256(experiment_sha256: str, plan: Sequence[Mapping[str, Any]]) -> str:
    """The plan hash: sha256 of the canonical JSON of
    ``{"experiment_sha256": <resolved experiment's sha256>, "plan": [<trial 1's
    conditions>, <trial 2's>, ...]}``, the participant's planned trials in order, each
    as :meth:`TrialPlan.conditions` (so drawn background gaps count). ``session_start``
    holds both parts, so the hash can be checked from the log alone."""
    document = {"experiment_sha256": experiment_sha256, "plan": list(plan)}
    return hashlib.sha256(canonical_json(document)).hexdigest()


def trial_name(index: int) -> str:
    return f"trial-{index:03d}.mcap"


def session_folder(root: Path, number: int) -> Path:
    """Session 1 is the participant's folder itself; session N its ``session-N/``."""
    return root if number == 1 else root / f"{SESSION_PREFIX}{number}"


@dataclass(frozen=True)
class Study:
    """One participant's planned trials: what a session runs, and what it is compared by."""

    experiment: str
    participant: str
    seed: int
    experiment_sha256: str
    indices: tuple[int, ...]
    plan: tuple[dict[str, Any], ...]
    """Each trial's conditions, in the order of ``indices``."""
    resolved: dict[str, Any] | None = None
    """The resolved experiment as JSON, kept in ``session_start`` to name what changed."""

    @cached_property
    def plan_sha256(self) -> str:
        return plan_sha256(self.experiment_sha256, self.plan)

    def start_record(self, number: int) -> dict[str, Any]:
        """The fields of ``session_start``."""
        record: dict[str, Any] = {
            "experiment": self.experiment, "participant": self.participant, "seed": self.seed,
            "session": number, "plan_sha256": self.plan_sha256,
            # The resolved experiment's sha256, under the name trial files use for it.
            "protocol_sha256": self.experiment_sha256,
            "trials": list(self.indices), "plan": list(self.plan)}
        if self.resolved is not None:
            record["resolved_experiment"] = self.resolved
        return record


# --- What the folder and the log hold ------------------------------------------------


@dataclass(frozen=True)
class TrialFiles:
    """One trial's files in a session folder."""

    final: bool = False
    partial: bool = False
    linked: bool = False
    """``final`` and ``partial`` are one file: the run stopped inside the finishing rename."""
    failed: tuple[int, ...] = ()
    """The N of every ``.failed-N`` copy already kept."""
    file_result: tuple[str, str] | None = None
    """(outcome, reason) read from a finished file the log does not account for, when that
    file is complete and of this trial; None otherwise."""
    partial_result: tuple[str, str] | None = None
    """The same, read from a ``.partial`` file with no finished file beside it."""


@dataclass(frozen=True)
class TrialLog:
    """The log's last word on one trial: ``trial_start``, ``trial_end``, ``trial_failed`` or
    ``trial_skipped`` (an adaptive practice block's criterion left it unrun)."""

    last: str
    outcome: str | None = None
    reason: str | None = None


def scan_folder(folder: Path) -> dict[int, TrialFiles]:
    """The trial files in ``folder`` (not its sub-folders), by trial index."""
    found: dict[int, dict[str, Any]] = {}
    if not folder.is_dir():
        return {}
    for entry in folder.iterdir():
        match = _TRIAL_FILE.fullmatch(entry.name)
        if match is None or not entry.is_file():
            continue
        info = found.setdefault(int(match[1]), {"final": False, "partial": False, "failed": []})
        if match[3] is not None:
            info["failed"].append(int(match[3]))
        elif match[2]:
            info["partial"] = True
        else:
            info["final"] = True
    files = {}
    for index, info in found.items():
        linked = False
        if info["final"] and info["partial"]:
            linked = os.path.samefile(folder / trial_name(index),
                                      folder / (trial_name(index) + ".partial"))
        files[index] = TrialFiles(info["final"], info["partial"], linked,
                                  tuple(sorted(info["failed"])))
    return files


def trial_logs(records: Sequence[Mapping[str, Any]]) -> dict[int, TrialLog]:
    """The last ``trial_start``/``trial_end``/``trial_failed``/``trial_skipped`` record of
    each trial."""
    logs: dict[int, TrialLog] = {}
    for record in records:
        event, trial = record.get("event"), record.get("trial")
        if event in {"trial_start", "trial_end", "trial_failed", "trial_skipped"} \
                and isinstance(trial, int):
            logs[trial] = TrialLog(str(event), record.get("outcome"), record.get("reason"))
    return logs


def read_file_result(path: Path, study: Study, index: int) -> tuple[str, str] | None:
    """(outcome, reason) of a trial file if it is complete (the writer finished it, CRCs
    checked, and it holds its ``/trial/summary`` and outcome) and is trial ``index`` of this
    study; None if it is anything else."""
    from bikesim.record.mcap import read_trial
    from bikesim.record.recover import written_to_the_end

    if not written_to_the_end(path):
        return None
    try:
        trial = read_trial(path, topics=["/trial/summary"])
    except BikesimError:
        return None
    meta = trial.metadata.get("trial", {})
    try:
        conditions = orjson.loads(meta.get("conditions", "null"))
    except orjson.JSONDecodeError:
        return None
    expected = study.plan[study.indices.index(index)]
    if (meta.get("trial_index") != str(index) or meta.get("participant") != study.participant
            or meta.get("protocol_sha256") != study.experiment_sha256
            or canonical_json(conditions) != canonical_json(expected)
            or not trial.topic("/trial/summary") or "outcome" not in meta):
        return None
    return meta["outcome"], meta.get("reason", "")


# --- Deciding ------------------------------------------------------------------------

Action = Literal["done", "adopt", "run"]


@dataclass(frozen=True)
class TrialDecision:
    """What to do with one planned trial, and which of its files to rename first."""

    index: int
    action: Action
    outcome: str | None = None
    """done, adopt: the trial's outcome."""
    reason: str | None = None
    failure: str | None = None
    """run: why the earlier attempt counts as failed (None when it was never started)."""
    moves: tuple[tuple[str, str], ...] = ()
    """(from, to) file names in the session folder, renamed in this order."""
    drop_link: bool = False
    """Remove the ``.partial`` name of a finished file that has both names."""
    completes_name: bool = False
    """adopt: the finished file still has its ``.partial`` name; the first move renames it
    to its final name."""

    @property
    def file(self) -> str:
        return trial_name(self.index)

    @property
    def kept(self) -> list[str]:
        return [target for _, target in self.moves]

    def describe(self) -> str:
        """One line for the operator."""
        if self.action == "done" and self.outcome == "skipped":
            return f"trial {self.index}: skipped ({self.reason})"
        if self.action == "done":
            text = f"trial {self.index}: already done ({self.outcome}), {self.file}"
        elif self.action == "adopt" and self.completes_name:
            return (f"trial {self.index}: already done ({self.outcome}), {self.file}; the run "
                    f"stopped after the file's last byte, before renaming it from "
                    f"{self.file}.partial: it is renamed and its end logged now")
        elif self.action == "adopt":
            text = (f"trial {self.index}: already done ({self.outcome}), {self.file}; the run "
                    "stopped before logging its end, which is logged now")
        elif self.failure is None:
            return f"trial {self.index}: to run"
        else:
            kept = (f"kept as {', '.join(self.kept)}" if self.moves
                    else "no file of it was written")
            return f"trial {self.index}: {self.failure}; {kept}; running it again"
        if self.moves:
            text += f"; a stray file is kept as {', '.join(self.kept)}"
        return text


def decide(folder: Path, indices: Sequence[int], files: Mapping[int, TrialFiles],
           logs: Mapping[int, TrialLog]) -> tuple[TrialDecision, ...]:
    """What to do with each planned trial (see the module's docstring); pure.

    A trial the log records as finished whose file is missing is an :class:`InputError`
    (``folder`` names it): running it again would silently ride it twice."""
    decisions = []
    for index in indices:
        have = files.get(index, TrialFiles())
        log = logs.get(index)
        name = trial_name(index)
        final, partial = have.final, have.partial and not have.linked
        numbers = iter(range(max(have.failed, default=0) + 1, sys.maxsize))
        ended_well = log is not None and log.last == "trial_end" and log.outcome != "aborted"
        ended_aborted = log is not None and log.last == "trial_end"
        finished = have.partial_result
        if log is not None and log.last == "trial_skipped" and not final and not have.partial:
            decisions.append(TrialDecision(index, "done", "skipped", log.reason))
            continue
        if (partial and not final and not ended_aborted and finished is not None
                and finished[0] != "aborted"):
            decisions.append(TrialDecision(index, "adopt", finished[0], finished[1], None,
                                           ((name + ".partial", name),), completes_name=True))
            continue
        moves: list[tuple[str, str]] = []
        if partial:
            moves.append((name + ".partial", f"{name}.partial.failed-{next(numbers)}"))
        if ended_well and log is not None:
            if not final:
                raise InputError(f"is missing, but {LOG_NAME} records trial {index} as finished "
                                 f"({log.outcome}); put the file back, or pass --new-session to "
                                 "start a new session", file=folder / name)
            decisions.append(TrialDecision(index, "done", log.outcome, log.reason, None,
                                           tuple(moves), have.linked))
            continue
        result = have.file_result
        if final and not ended_aborted and result is not None and result[0] != "aborted":
            decisions.append(TrialDecision(index, "adopt", result[0], result[1], None,
                                           tuple(moves), have.linked))
            continue
        if final:
            moves.append((name, f"{name}.failed-{next(numbers)}"))
        if log is not None and log.last == "trial_end":
            failure: str | None = f"aborted ({log.reason})" if log.reason else "aborted"
        elif log is not None and log.last == "trial_start":
            failure = "in flight when the previous run stopped"
        elif moves:
            failure = "left unfinished"
        else:
            failure = None  # never started, or its failure is logged and its files kept already
        decisions.append(TrialDecision(index, "run", failure=failure, moves=tuple(moves),
                                       drop_link=have.linked))
    return tuple(decisions)


# --- Telling what changed ------------------------------------------------------------


def _short(value: Any, limit: int = 40) -> str:
    text = orjson.dumps(value).decode()
    return text if len(text) <= limit else text[: limit - 3] + "..."


def diff_paths(old: Any, new: Any, prefix: str = "") -> list[str]:
    """Where two JSON values differ: ``path old → new`` for each changed leaf."""
    if isinstance(old, dict) and isinstance(new, dict):
        found = []
        for key in [*new, *(k for k in old if k not in new)]:
            path = f"{prefix}.{key}" if prefix else str(key)
            if key not in old:
                found.append(f"{path} added")
            elif key not in new:
                found.append(f"{path} removed")
            else:
                found.extend(diff_paths(old[key], new[key], path))
        return found
    if isinstance(old, list) and isinstance(new, list) and len(old) == len(new):
        return [change for i, (a, b) in enumerate(zip(old, new, strict=True))
                for change in diff_paths(a, b, f"{prefix}[{i}]")]
    if canonical_json(old) == canonical_json(new):
        return []
    return [f"{prefix or 'value'} {_short(old)} → {_short(new)}"]


def _listing(items: Sequence[str], limit: int = 3) -> str:
    shown = ", ".join(items[:limit])
    return shown + (f" and {len(items) - limit} more" if len(items) > limit else "")


def describe_change(start: Mapping[str, Any], study: Study) -> str:
    """What differs between a session's ``session_start`` and ``study``, in one line."""
    parts = []
    old_plan = start.get("plan")
    if isinstance(old_plan, list):
        if len(old_plan) != len(study.plan):
            parts.append(f"{len(old_plan)} → {len(study.plan)} trials")
        differ = [(study.indices[i], diff_paths(old, new))
                  for i, (old, new) in enumerate(zip(old_plan, study.plan, strict=False))
                  if canonical_json(old) != canonical_json(new)]
        if differ:
            first, changes = differ[0]
            if len(differ) == 1:
                parts.append(f"the conditions of trial {first} differ ({_listing(changes)})")
            else:
                which = _listing([str(index) for index, _ in differ], 6)
                parts.append(f"the conditions of trials {which} differ (trial {first}: "
                             f"{_listing(changes)})")
    old_sha = start.get("protocol_sha256")
    if old_sha != study.experiment_sha256:
        text = (f"the resolved experiment's sha256 changed ({str(old_sha)[:12]} → "
                f"{study.experiment_sha256[:12]})")
        old_resolved = start.get("resolved_experiment")
        if isinstance(old_resolved, dict) and study.resolved is not None:
            changes = diff_paths(old_resolved, study.resolved)
            # A changed trial is already named by its conditions above.
            if parts:
                changes = [c for c in changes if not c.startswith("trials")]
            if changes:
                text += f" at {_listing(changes)}"
        parts.append(text)
    if not parts:
        parts.append(f"the plan hash changed ({str(start.get('plan_sha256'))[:12]} → "
                     f"{study.plan_sha256[:12]})")
    return "; ".join(parts)


# --- A session to run ----------------------------------------------------------------


@dataclass(frozen=True)
class SessionPlan:
    """Where the participant's trials go this time and what to do with each planned one."""

    root: Path
    number: int
    kind: Literal["new", "resume"]
    decisions: tuple[TrialDecision, ...]
    damaged_lines: tuple[int, ...] = ()
    earlier: tuple[int, ...] = field(default=())
    """The numbers of the sessions before this one (a new session leaves them untouched)."""

    @property
    def folder(self) -> Path:
        return session_folder(self.root, self.number)

    @property
    def log_path(self) -> Path:
        return self.folder / LOG_NAME

    @property
    def to_run(self) -> tuple[int, ...]:
        return tuple(d.index for d in self.decisions if d.action == "run")

    @property
    def done(self) -> tuple[int, ...]:
        return tuple(d.index for d in self.decisions if d.action != "run")

    @property
    def writes(self) -> bool:
        """Whether starting this session changes anything on disk before the first trial."""
        return self.kind == "new" or any(
            d.action != "done" or d.moves or d.drop_link for d in self.decisions)

    def report(self, participant: str) -> list[str]:
        """What ``bikesim run`` prints before running anything."""
        lines = []
        if self.damaged_lines:
            lines.append(f"{self.log_path}: line{'s' if len(self.damaged_lines) > 1 else ''} "
                         f"{', '.join(map(str, self.damaged_lines))} not JSON (a write cut short); "
                         "ignored")
        total = len(self.decisions)
        if self.kind == "new":
            if self.earlier:
                lines.append(f"new session {self.number} of {participant} in {self.folder}; the "
                             f"files of session{'s' if len(self.earlier) > 1 else ''} "
                             f"{', '.join(map(str, self.earlier))} are left as they are")
            return lines
        if not self.to_run:
            done = (f"the only trial of {participant} is" if total == 1
                    else f"all {total} trials of {participant} are")
            lines.append(f"{done} done (session {self.number}, {self.folder}); nothing to run")
            lines.extend(d.describe() for d in self.decisions if d.action == "adopt" or d.moves)
            return lines
        lines.append(f"resuming session {self.number} of {participant} in {self.folder}: "
                     f"{len(self.done)} of {plural(total, 'trial')} done, {len(self.to_run)} to run")
        lines.extend(d.describe() for d in self.decisions)
        return lines


def _has_session(folder: Path) -> bool:
    """Whether ``folder`` holds a session log or any trial file."""
    if not folder.is_dir():
        return False
    return (folder / LOG_NAME).exists() or any(_TRIAL_FILE.fullmatch(p.name)
                                               for p in folder.iterdir())


def existing_sessions(root: Path) -> list[int]:
    """The numbers of the participant's sessions: 1 if its folder holds a log or trial
    files, and N for every ``session-N/`` folder."""
    numbers = [1] if _has_session(root) else []
    if root.is_dir():
        for entry in root.iterdir():
            suffix = entry.name.removeprefix(SESSION_PREFIX)
            if entry.name.startswith(SESSION_PREFIX) and suffix.isdigit() and int(suffix) >= 2 \
                    and entry.is_dir():
                numbers.append(int(suffix))
    return sorted(numbers)


def prepare_session(root: Path, study: Study, *, new_session: bool = False) -> SessionPlan:
    """Decide, reading only, what this run does. Raises :class:`InputError` (nothing has
    been written) for a changed plan or a folder that cannot be resumed."""
    sessions = existing_sessions(root)
    fresh = tuple(TrialDecision(index, "run") for index in study.indices)
    if not sessions:
        return SessionPlan(root, 1, "new", fresh)
    latest = sessions[-1]
    folder = session_folder(root, latest)
    earlier = tuple(n for n in sessions if n < latest)
    if not _has_session(folder):
        # An empty session folder: a --new-session stopped before its first record.
        return SessionPlan(root, latest, "new", fresh, earlier=earlier)
    if new_session:
        return SessionPlan(root, latest + 1, "new", fresh, earlier=tuple(sessions))
    log = read_session_log(folder / LOG_NAME)
    start = next((r for r in log.records if r["event"] == "session_start"), None)
    hint = (f"pass --new-session to start session {latest + 1} in "
            f"{session_folder(root, latest + 1)}, or another --out")
    if start is None:
        if not any(_TRIAL_FILE.fullmatch(p.name) for p in folder.iterdir()):
            # A log whose first record was cut short (the disk full, the power cut) and no
            # trial: the session never began. It begins now, after the damaged line.
            return SessionPlan(root, latest, "new", fresh, earlier=earlier)
        raise InputError(f"holds trial files but no session_start record in {LOG_NAME}, so "
                         f"bikesim cannot tell which plan they belong to; {hint}", file=folder)
    recorded = start.get("plan_sha256")
    if recorded is None and isinstance(start.get("plan"), list) and "protocol_sha256" in start:
        # Logs from before plan hashes: the hash follows from what they hold.
        recorded = plan_sha256(str(start["protocol_sha256"]), start["plan"])
    if recorded != study.plan_sha256:
        raise InputError(f"the plan changed since session {latest} of {study.participant} began: "
                         f"{describe_change(start, study)}; bikesim does not mix two plans in one "
                         f"session: {hint}", file=folder)
    logs = trial_logs(log.records)
    files = scan_folder(folder)
    for index in study.indices:
        have, last = files.get(index), logs.get(index)
        if have is None or (last is not None and last.last == "trial_end"):
            continue
        if have.final:
            files[index] = dataclasses.replace(have, file_result=read_file_result(
                folder / trial_name(index), study, index))
        elif have.partial:
            files[index] = dataclasses.replace(have, partial_result=read_file_result(
                folder / (trial_name(index) + ".partial"), study, index))
    decisions = decide(folder, study.indices, files, logs)
    return SessionPlan(root, latest, "resume", decisions, log.damaged_lines, earlier)


# --- Writing -------------------------------------------------------------------------


def start_session(plan: SessionPlan, study: Study) -> SessionLog:
    """Create or pick up the session: its first records, the failed trials' files
    renamed and their failures logged. Returns the log to append the trials to."""
    try:
        plan.folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the output folder ({exc.strerror})",
                         file=plan.folder) from None
    log = SessionLog(plan.log_path)
    if plan.kind == "new":
        log.append("session_start", **study.start_record(plan.number))
        return log
    if not plan.writes:
        return log
    log.append("session_resume", session=plan.number, plan_sha256=study.plan_sha256,
               seed=study.seed, done=list(plan.done), to_run=list(plan.to_run),
               **({"damaged_lines": list(plan.damaged_lines)} if plan.damaged_lines else {}))
    folder = plan.folder
    for decision in plan.decisions:
        if decision.drop_link:
            final, second = folder / decision.file, folder / (decision.file + ".partial")
            # Both names are one file: dropping one loses nothing.
            if os.path.samefile(final, second):
                os.unlink(second)
        for source, target in decision.moves:
            move_without_overwriting(folder, source, target)
        fsync_folder(folder)
        if decision.action == "adopt":
            log.append("trial_end", trial=decision.index, file=decision.file,
                       outcome=decision.outcome, reason=decision.reason, logged_after_restart=True,
                       **({"renamed_from": decision.file + ".partial"}
                          if decision.completes_name else {}))
        elif decision.action == "run" and decision.failure is not None:
            log.append("trial_failed", trial=decision.index, file=decision.file,
                       reason=decision.failure, kept=decision.kept)
        elif decision.moves:
            log.append("files_kept", trial=decision.index, kept=decision.kept)
    return log


def resolved_json(resolved_yaml: str) -> dict[str, Any] | None:
    """The resolved experiment (YAML) as plain JSON values, or None if it does not read
    back as a mapping: it only serves to name what changed."""
    from ruamel.yaml import YAML
    from ruamel.yaml.error import YAMLError

    try:
        value = YAML(typ="safe", pure=True).load(resolved_yaml)
        return orjson.loads(orjson.dumps(value)) if isinstance(value, dict) else None
    except (YAMLError, TypeError):
        return None
