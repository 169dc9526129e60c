#!/bin/sh
# test_window.sh - svo-view's window (GLFW), driven by scripted keys (SVO_VIEW_KEYS, one per
# finished frame) on an X server in memory (xvfb-run, Mesa's llvmpipe through GLX): the
# window's first frame is the headless image of the same options to the byte, on the GPU
# and with --cpu; moving the light (the shadow cache rebuilt), the shadow, lighting and mode
# keys each change the picture; P writes it; a resize re-levels the shadow cache; D turns
# --lod on and off; the script's end quits with status 0.
bin="${SVO_BINARY_DIR:?}/bin"
me=test_window
for t in svo-gen svo-pack svo-view; do
    [ -x "$bin/$t" ] || { echo "$me: skipped: $bin/$t not built"; exit 77; }
done
command -v xvfb-run >/dev/null 2>&1 ||
    { echo "$me: skipped: xvfb-run not installed (tools/dev setup test installs xvfb)"; exit 77; }
tmp=$(mktemp -d "${TMPDIR:-/tmp}/svo-window-XXXXXX") || exit 1
trap 'rm -rf "$tmp"' EXIT
fails=0
checks=0
fail() { echo "$me: FAIL: $*"; fails=$((fails + 1)); }
check() { checks=$((checks + 1)); }

"$bin/svo-gen" --res 64 -q -o "$tmp/v.svol" && "$bin/svo-pack" "$tmp/v.svol" -q -o "$tmp/v.svo" ||
    { echo "$me: FAIL: could not make the volume"; exit 1; }

# A sanitized build preloads a dlclose that keeps Mesa's driver mapped (see the file it names).
preload=
[ -n "${SVO_WINDOW_PRELOAD:-}" ] &&
    preload="LD_PRELOAD=$SVO_WINDOW_PRELOAD ASAN_OPTIONS=${ASAN_OPTIONS:+$ASAN_OPTIONS:}verify_asan_link_order=0"

# window DIR KEYS OPTS...: svo-view in a window under xvfb-run, in DIR, pressing KEYS, on $vol.
vol="$tmp/v.svo"
window() {
    _d=$1 _k=$2
    shift 2
    mkdir -p "$_d"
    (cd "$_d" && SVO_VIEW_KEYS=$_k timeout 300 xvfb-run -a -s "-screen 0 1024x768x24" \
        env $preload "$bin/svo-view" --size 320x240 "$@" "$vol" >"$_d/log" 2>&1)
}

# The GPU: a frame, then each key's.
window "$tmp/gpu" P,RIGHT,P,H,P,L,P,M,P
rc=$?
check
[ $rc -eq 0 ] || fail "window (GPU): exit $rc: $(tail -n 3 "$tmp/gpu/log")"
for i in 0 1 2 3 4; do
    check
    grep -q "wrote svo-view-00$i.png" "$tmp/gpu/log" && [ -s "$tmp/gpu/svo-view-00$i.png" ] ||
        fail "window (GPU): no screenshot $i: $(tail -n 3 "$tmp/gpu/log")"
done
"$bin/svo-view" --headless --gpu --size 320x240 --screenshot "$tmp/gpu.png" "$tmp/v.svo" >/dev/null 2>&1
check
cmp -s "$tmp/gpu.png" "$tmp/gpu/svo-view-000.png" ||
    fail "the window's first frame is not the headless GPU image"
# RIGHT moves the light (the cache is rebuilt), H the shadows (cache -> off), L the
# lighting (scatter -> absorb), M the mode (octree -> texture): each changes the picture.
set -- "light moved" "shadows off" "absorb" "texture mode"
for i in 0 1 2 3; do
    check
    cmp -s "$tmp/gpu/svo-view-00$i.png" "$tmp/gpu/svo-view-00$((i + 1)).png" &&
        fail "window (GPU): the picture after '$1' is the one before"
    shift
done

# --cpu: the window shows the CPU's frame.
window "$tmp/cpu" P --cpu
rc=$?
check
[ $rc -eq 0 ] || fail "window (--cpu): exit $rc: $(tail -n 3 "$tmp/cpu/log")"
"$bin/svo-view" --headless --cpu --size 320x240 --screenshot "$tmp/cpu.png" "$tmp/v.svo" >/dev/null 2>&1
check
cmp -s "$tmp/cpu.png" "$tmp/cpu/svo-view-000.png" ||
    fail "the window's --cpu frame is not the headless --cpu image"

# A resize after a first frame: the shadow cache's default level follows the image's point
# budget (for this 128^3 volume level 6 at 320x240, 7 at 640x480), so the resized window's
# frame is the headless image of the new size, not the old level's.
"$bin/svo-gen" --res 128 -q -o "$tmp/w.svol" && "$bin/svo-pack" "$tmp/w.svol" -q -o "$tmp/w.svo" ||
    { echo "$me: FAIL: could not make the 128^3 volume"; exit 1; }
vol="$tmp/w.svo"
window "$tmp/size" P,SIZE=640x480,P
rc=$?
vol="$tmp/v.svo"
"$bin/svo-view" --headless --gpu --size 640x480 --screenshot "$tmp/size7.png" "$tmp/w.svo" >/dev/null 2>&1
"$bin/svo-view" --headless --gpu --size 640x480 --shadow-depth 6 --screenshot "$tmp/size6.png" "$tmp/w.svo" >/dev/null 2>&1
check
[ $rc -eq 0 ] && cmp -s "$tmp/size7.png" "$tmp/size/svo-view-001.png" ||
    fail "window: after SIZE=640x480 the frame is not the headless 640x480 image: exit $rc: $(tail -n 3 "$tmp/size/log")"
check
cmp -s "$tmp/size6.png" "$tmp/size7.png" && fail "window: the cache's levels 6 and 7 give the same 640x480 image"

# D turns --lod off and on (here --lod 8: nodes of 2 voxels, 6 pixels, integrated whole):
# the frames are the headless images with and without it, and they differ; the shadow cache
# is made again each time (with every parent's value, then without).
window "$tmp/lod" P,D,P,D,P --lod 8
rc=$?
"$bin/svo-view" --headless --gpu --size 320x240 --lod 8 --screenshot "$tmp/lod8.png" "$vol" >/dev/null 2>&1
check
[ $rc -eq 0 ] && cmp -s "$tmp/lod8.png" "$tmp/lod/svo-view-000.png" && cmp -s "$tmp/gpu.png" "$tmp/lod/svo-view-001.png" &&
    cmp -s "$tmp/lod8.png" "$tmp/lod/svo-view-002.png" ||
    fail "window: D: the frames are not the headless --lod 8, exact, --lod 8 images: exit $rc: $(tail -n 3 "$tmp/lod/log")"
check
cmp -s "$tmp/lod8.png" "$tmp/gpu.png" && fail "window: --lod 8 gives the exact image"

# A name that is not a key is said once and skipped.
window "$tmp/bad" NOSUCHKEY,P
rc=$?
check
[ $rc -eq 0 ] && grep -q "'NOSUCHKEY' is not a key name" "$tmp/bad/log" && [ -s "$tmp/bad/svo-view-000.png" ] ||
    fail "window: a bad key name: exit $rc: $(tail -n 3 "$tmp/bad/log")"

echo "$me: $checks checks, $fails failed"
[ $fails -eq 0 ]
