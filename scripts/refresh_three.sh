#!/usr/bin/env bash
# Refresh the viewer's browser library from the npm registry: three.js at the pinned version (or the
# one given), its ES module build, its orbit controls and its licence, copied unedited into
# src/conformap/view/vendor/, the tarball's integrity checked against the registry's.
# Usage: scripts/refresh_three.sh [VERSION]
set -euo pipefail
cd "$(dirname "$0")/.."
version=${1:-$(sed -n 's/^version: //p' src/conformap/view/vendor/README.md)}
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
(cd "$work" && npm pack --silent "three@$version" >/dev/null)
tarball="$work/three-$version.tgz"
want=$(npm view "three@$version" dist.integrity)
have="sha512-$(openssl dgst -sha512 -binary "$tarball" | base64 -w0)"
[ "$want" = "$have" ] || { echo "integrity mismatch: registry $want, tarball $have" >&2; exit 1; }
tar -xzf "$tarball" -C "$work"
out=src/conformap/view/vendor
cp "$work/package/build/three.module.min.js" "$out/three.module.min.js"
cp "$work/package/examples/jsm/controls/OrbitControls.js" "$out/OrbitControls.js"
cp "$work/package/LICENSE" "$out/LICENSE"
cat > "$out/README.md" <<END
# three.js, as published on npm (MIT licence: LICENSE)

Unedited copies of \`build/three.module.min.js\` and \`examples/jsm/controls/OrbitControls.js\` from
the npm package, refreshed by \`scripts/refresh_three.sh\`; conformap's viewer embeds them in each
page it writes, so the page needs no network.

version: $version
tarball: https://registry.npmjs.org/three/-/three-$version.tgz
integrity: $want
END
echo "three.js $version -> $out"
