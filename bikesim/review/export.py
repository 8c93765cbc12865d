"""Tables out of trial files: one file per channel, or one row per trial, as Parquet or CSV."""

from __future__ import annotations

from collections.abc import Mapping
from pathlib import Path
from typing import Any, Literal, get_args

import orjson
import pandas as pd

from bikesim.errors import InputError
from bikesim.review.trial import TrialView

TableFormat = Literal["parquet", "csv"]
TABLE_FORMATS: tuple[str, ...] = get_args(TableFormat)


def table_name(topic: str) -> str:
    """The file stem of a channel's table: ``/bike/state`` → ``bike_state``."""
    return topic.strip("/").replace("/", "_")


def check_format(value: str, option: str = "--format") -> TableFormat:
    if value not in TABLE_FORMATS:
        raise InputError(f"must be one of {', '.join(TABLE_FORMATS)}", field=option, value=value,
                         has_value=True)
    return value  # type: ignore[return-value]  # checked against the Literal's values just above


def _cell(value: Any) -> Any:
    return orjson.dumps(value).decode() if isinstance(value, Mapping | list) else value


def flat(frame: pd.DataFrame) -> pd.DataFrame:
    """``frame`` with nested values (objects, lists) as JSON text, which CSV and Parquet
    store alike whatever shape each row's value has."""
    out = frame.copy()
    for column in out.columns:
        if out[column].dtype == object and any(isinstance(v, Mapping | list) for v in out[column]):
            out[column] = [_cell(value) for value in out[column]]
    return out


def read_parquet(path: Path) -> pd.DataFrame:
    """A Parquet table read into pandas on the calling thread alone. With pyarrow 23's thread
    pool, a process that had read one aborted at exit about one time in four on a loaded
    two-core machine ("terminate called without an active exception", exit code 134 in place
    of the command's own), after its work was done; bikesim's tables are small enough that
    threads buy nothing. pyarrow's own errors pass through to the caller."""
    return pd.read_parquet(path, use_threads=False)


def write_table(frame: pd.DataFrame, path: Path, fmt: TableFormat) -> None:
    """Write ``frame`` to a new file at ``path``; an existing file is never replaced."""
    try:
        # "x": the file must not exist, checked by the OS at the moment it is created.
        if fmt == "parquet":
            with open(path, "xb") as stream:
                flat(frame).to_parquet(stream, index=False)
        else:
            with open(path, "x", newline="", encoding="utf-8") as text:
                flat(frame).to_csv(text, index=False)
    except FileExistsError:
        raise InputError("already exists; bikesim never overwrites it", file=path) from None
    except OSError as exc:
        raise InputError(f"cannot write the table ({exc.strerror})", file=path) from None


def export_targets(view: TrialView, folder: Path, fmt: TableFormat) -> dict[str, Path]:
    """Each channel of ``view`` and the file ``<channel>.<fmt>`` in ``folder`` it is exported
    to; refused if any of them exists."""
    targets = {topic: folder / f"{table_name(topic)}.{fmt}" for topic in view.topics}
    for path in targets.values():
        if path.exists():
            raise InputError("already exists; bikesim never overwrites it", file=path,
                             field="--export")
    return targets


def export_tables(view: TrialView, folder: Path, fmt: TableFormat) -> list[Path]:
    """Write every channel of ``view`` as ``<channel>.<fmt>`` (``bike_state.parquet``, …)
    into ``folder``, created if missing; refuses, before writing anything, if any exists."""
    targets = export_targets(view, folder, fmt)
    if folder.exists() and not folder.is_dir():
        raise InputError("is not a folder", file=folder, field="--export")
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except OSError as exc:
        raise InputError(f"cannot create the folder ({exc.strerror})", file=folder,
                         field="--export") from None
    tables = view.tables(targets)
    for topic, path in targets.items():
        write_table(tables[topic], path, fmt)
    return list(targets.values())
