"""The vendored three.js is what its manifest says: every file's SHA-256 as written by
scripts/vendor_three.sh, the MIT licence, and the version its own build declares. The files are
package data, so an installed bikesim serves them."""

from __future__ import annotations

import hashlib
import importlib.resources
import re

THREE = importlib.resources.files("bikesim.display") / "static" / "three"


def _manifest() -> dict[str, str]:
    lines = (THREE / "SHA256SUMS").read_text().splitlines()
    entries = {}
    for line in lines:
        digest, name = line.split(maxsplit=1)
        entries[name] = digest
    return entries


def test_every_vendored_file_is_in_the_manifest_with_its_sha256() -> None:
    manifest = _manifest()
    present = {node.name for node in THREE.iterdir() if node.is_file()} - {"SHA256SUMS"}
    assert set(manifest) == present
    assert {"three.module.js", "three.core.js", "LICENSE", "THREE_VERSION"} <= present
    for name, digest in manifest.items():
        assert hashlib.sha256((THREE / name).read_bytes()).hexdigest() == digest, name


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


def test_the_module_build_imports_only_the_core_beside_it() -> None:
    """The page's import map serves three.module.js; it must need nothing that is not shipped."""
    module = (THREE / "three.module.js").read_text()
    imported = set(re.findall(r"^(?:import|export) .* from '([^']+)';$", module, re.MULTILINE))
    assert imported == {"./three.core.js"}
