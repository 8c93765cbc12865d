#!/bin/sh
# Vendor three.js into the package, for the first-person view (bikesim/display/static/three/).
#
# Usage: scripts/vendor_three.sh VERSION        e.g. scripts/vendor_three.sh 0.187.0
#
# The view must never fetch anything at run time (no CDN), so the files ship as package data.
# This maintainer script takes them from the npm package `three`: it packs the release into a
# temporary folder, checks the tarball against the sha512 integrity the npm registry publishes
# for it, and extracts only what the page imports, with the licence. It writes THREE_VERSION
# and SHA256SUMS (sha256sum's format), which tests/display/test_three_vendored.py checks.
set -eu

if [ "$#" -ne 1 ]; then
    echo "usage: $0 VERSION (the npm version of three, e.g. 0.187.0)" >&2
    exit 2
fi
version=$1
root=$(cd "$(dirname "$0")/.." && pwd)
dest="$root/bikesim/display/static/three"
# What the page imports: three.module.js imports three.core.js. Add an addon here as a path
# inside the package (e.g. examples/jsm/utils/CameraUtils.js); it lands in addons/.
files="build/three.module.js build/three.core.js LICENSE"
addons="examples/jsm/controls/OrbitControls.js"

work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT

(cd "$work" && npm pack --silent "three@$version" >/dev/null)
tarball="$work/three-$version.tgz"
[ -f "$tarball" ] || { echo "npm pack did not write $tarball" >&2; exit 1; }

expected=$(npm view "three@$version" dist.integrity)
actual="sha512-$(openssl dgst -sha512 -binary "$tarball" | base64 -w0)"
if [ "$expected" != "$actual" ]; then
    echo "three@$version: tarball integrity $actual does not match the registry's $expected" >&2
    exit 1
fi

tar -xzf "$tarball" -C "$work"
rm -rf "$dest"
mkdir -p "$dest"
for f in $files; do
    cp "$work/package/$f" "$dest/$(basename "$f")"
done
if [ -n "$addons" ]; then
    mkdir -p "$dest/addons"
    for f in $addons; do
        cp "$work/package/$f" "$dest/addons/$(basename "$f")"
    done
fi
printf '%s\n' "$version" > "$dest/THREE_VERSION"
(cd "$dest" && find . -type f ! -name SHA256SUMS | sed 's|^\./||' | LC_ALL=C sort \
    | xargs sha256sum > SHA256SUMS)
echo "three@$version vendored into ${dest#"$root"/} (integrity $expected)"
