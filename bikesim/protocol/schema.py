"""JSON Schemas (draft 2020-12) of the experiment and protocol files, for editors.

An editor with the YAML language server completes and checks a file that starts with
``# yaml-language-server: $schema=<path of the schema>``. The schemas come from the
pydantic models; the loader checks more than a schema can say (scenario folders,
realisable streams, timing), so a file the schema accepts may still be refused.
"""

from __future__ import annotations

import importlib
import importlib.util
import json
import os
from pathlib import Path
from typing import Any

from pydantic import BaseModel

from bikesim.errors import InputError

DIALECT = "https://json-schema.org/draft/2020-12/schema"
"""The JSON Schema dialect pydantic writes."""

EXPERIMENT_SCHEMA = "experiment.schema.json"
PROTOCOL_SCHEMA = "protocol.schema.json"

_PROTOCOL_MODULE = "bikesim.protocol.protocol"
_PROTOCOL_MODELS = ("ProtocolSettings", "ProtocolFile", "Protocol")
"""Names the protocol file's model may have in :mod:`bikesim.protocol.protocol`."""


def file_schema(model: type[BaseModel], title: str) -> dict[str, Any]:
    """``model``'s JSON Schema as a document of its own: dialect, title, then pydantic's schema."""
    schema = model.model_json_schema()
    schema.pop("title", None)
    return {"$schema": DIALECT, "title": title, **schema}


def schemas() -> dict[str, dict[str, Any]]:
    """File name → schema: the experiment file's, and the protocol file's where its model exists."""
    from bikesim.protocol.experiment import Experiment

    found = {EXPERIMENT_SCHEMA: file_schema(Experiment, "bikesim experiment file")}
    protocol = protocol_model()
    if protocol is not None:
        found[PROTOCOL_SCHEMA] = file_schema(protocol, "bikesim protocol file")
    return found


def protocol_model() -> type[BaseModel] | None:
    """The protocol file's model, or None in a bikesim without protocol files."""
    if importlib.util.find_spec(_PROTOCOL_MODULE) is None:
        return None
    module = importlib.import_module(_PROTOCOL_MODULE)
    for name in _PROTOCOL_MODELS:
        model = getattr(module, name, None)
        if isinstance(model, type) and issubclass(model, BaseModel):
            return model
    raise RuntimeError(f"{_PROTOCOL_MODULE} has none of the models {', '.join(_PROTOCOL_MODELS)}")


def schema_text(schema: dict[str, Any]) -> str:
    """The schema as the file holds it: indented, keys in pydantic's order, one newline at the end."""
    return json.dumps(schema, indent=2, ensure_ascii=False) + "\n"


def write_schemas(folder: Path) -> list[Path]:
    """Write every schema into ``folder`` (created if need be); returns the files written.

    Each file is written beside itself and renamed into place, so an editor never reads
    half a schema.
    """
    try:
        folder.mkdir(parents=True, exist_ok=True)
    except FileExistsError:
        raise InputError("is a file, not a folder", file=folder) from None
    except OSError as exc:
        raise InputError(f"cannot create the folder ({exc.strerror})", file=folder) from None
    written = []
    for name, schema in schemas().items():
        path = folder / name
        partial = folder / f".{name}.partial"
        try:
            partial.write_text(schema_text(schema), encoding="utf-8")
            os.replace(partial, path)
        except OSError as exc:
            partial.unlink(missing_ok=True)
            raise InputError(f"cannot write ({exc.strerror})", file=path) from None
        written.append(path)
    return written
