#!/bin/sh
# tools/demo.sh BUILD_DIR - called by `tools/dev demo`: makes a 128^3 thesis-noise volume,
# packs it, prints svo-info of both files, then shows it (a window when a display exists,
# else a headless PNG).
set -eu
build=$1
bin="$build/bin"
out="${SVO_DEMO_DIR:-$build/demo}"
mkdir -p "$out"
"$bin/svo-gen" --res 128 -o "$out/demo.svol"
"$bin/svo-pack" "$out/demo.svol" -o "$out/demo.svo"
"$bin/svo-info" "$out/demo.svol" "$out/demo.svo"
if [ -x "$bin/svo-view" ]; then
    if [ -n "${DISPLAY:-}${WAYLAND_DISPLAY:-}" ]; then
        "$bin/svo-view" "$out/demo.svo"
    else
        "$bin/svo-view" --headless --size 640x480 --screenshot "$out/demo.png" "$out/demo.svo"
        echo "demo: no display; rendered $out/demo.png"
    fi
fi
