"""The vendored three.js is what its manifest says: every file's SHA-256 as written by
scripts/vendor_three.sh, the MIT licence, and the version its own build declares. The files are
package data, so an installed bikesim serves them."""

from __future__ import annotations

import hashlib
import importlib.resources
import re
from collections.abc import Iterator
from importlib.resources.abc import Traversable

THREE = importlib.resources.files("bikesim.display") / "static" / "three"


def _manifest() -> dict[str, str]:
    lines = (THREE / "SHA256SUMS").read_text().splitlines()
    entries = {}
    for line in lines:
        digest, name = line.split(maxsplit=1)
        entries[name] = digest
    return entries


def _files(folder: Traversable, prefix: str = "") -> Iterator[str]:
    """The paths of every file under ``folder``, relative to it, with ``/`` between parts."""
    for node in folder.iterdir():
        if node.is_file():
            yield prefix + node.name
        else:
            yield from _files(node, f"{prefix}{node.name}/")


def _node(relative: str) -> Traversable:
    node = THREE
    for part in relative.split("/"):
        node = node / part
    return node


def test_every_vendored_file_is_in_the_manifest_with_its_sha256() -> None:
    manifest = _manifest()
    present = set(_files(THREE)) - {"SHA256SUMS"}
    assert set(manifest) == present
    assert {"three.module.js", "three.core.js", "LICENSE", "THREE_VERSION",
            "addons/OrbitControls.js"} <= present
    for name, digest in manifest.items():
        assert hashlib.sha256(_node(name).read_bytes()).hexdigest() == digest, name


def test_the_licence_is_three_js_mit_licence() -> None:
    licence = (THREE / "LICENSE").read_text()
    assert licence.startswith("The MIT License")
    assert "three.js authors" in licence
    assert "Permission is hereby granted, free of charge" in licence
    assert 'THE SOFTWARE IS PROVIDED "AS IS", WITHOUT WARRANTY OF ANY KIND' in licence


def test_the_version_file_matches_the_revision_the_build_declares() -> None:
    version = (THREE / "THREE_VERSION").read_text().strip()
    revision = re.search(r"^const REVISION = '(\d+)';$", (THREE / "three.core.js").read_text(),
                         re.MULTILINE)
    assert revision is not None
    major, minor, patch = version.split(".")
    assert (major, minor, patch) == ("0", revision.group(1), "0")


def test_the_orbit_controls_import_only_three_itself() -> None:
    """The replay's free camera: its one import is the name the page's import map serves."""
    controls = (THREE / "addons" / "OrbitControls.js").read_text()
    imported = set(re.findall(r"^} from '([^']+)';$|^import .* from '([^']+)';$", controls,
                              re.MULTILINE))
    assert {name for pair in imported for name in pair if name} == {"three"}


def test_the_module_build_imports_only_the_core_beside_it() -> None:
    """The page's import map serves three.module.js; it must need nothing that is not shipped."""
    module = (THREE / "three.module.js").read_text()
    imported = set(re.findall(r"^(?:import|export) .* from '([^']+)';$", module, re.MULTILINE))
    assert imported == {"./three.core.js"}
