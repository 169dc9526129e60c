#!/bin/sh
# test_peers.sh - equal work for tools/bench/bench.sh peers: NanoVDB's own DDA against our octree.
#
# The benchmark peers (bench_nanovdb: nanovdb::HDDA in double; bench_pnanovdb: PNanoVDB.h's
# HDDA in a GLSL compute shader) and svo-view --volume-only --world-units render the same
# camera's per-pixel optical depth of the same smoke (a .vdb for the peers, the .svo packed
# from the same volume for us). Each peer's tau must agree with svo-view's (--cpu for the
# C++ peer, the GL octree for the GLSL one: the pairs the benchmark times) within float
# rounding: mean relative difference <= 1e-4, max <= 1e-2 (pixels above 1e-3 of the largest
# tau; fainter ones clip a voxel's corner; tau clamped at the stop, ln 1000). A wrong camera, placement or integration in a
# peer or in svo-view fails; the test checks that it notices a camera moved by 0.1 voxel.
# Cameras: a three-quarter view, an axis-aligned one (the centre column and row of an odd
# image have direction components exactly 0) from outside, and one from inside the box;
# each with rays stopping at svo-view's tau (ln 1000) and with --no-ray-stop; and a view
# into a box that ends on a NanoVDB node edge. Also
# ../shared/testdata/vdb/smoke_000002.vdb (a Blender smoke: voxel 0.133, offset box) when
# that folder is there. Skips (77) when the peers are not built (no libnanovdb-dev); GL
# missing fails unless SVO_TEST_ALLOW_NO_GL=1 (then the GLSL half is skipped).
set -eu
bin="${SVO_BINARY_DIR:?}/bin"
src="${SVO_SOURCE_DIR:?}"
for t in svo-gen svo-pack svo-view svo-accuracy bench_nanovdb bench_pnanovdb; do
    if [ ! -x "$bin/$t" ]; then
        echo "test_peers: $bin/$t is not built (peers need libnanovdb-dev): skipped"
        exit 77
    fi
done
work=$(mktemp -d "${TMPDIR:-/tmp}/test_peers.XXXXXX")
trap 'rm -rf "$work"' EXIT

gl=1
"$bin/svo-gen" --res 64 -q -o "$work/n64.svol"
"$bin/svo-gen" --import "$work/n64.svol" -q -o "$work/n64.vdb"
"$bin/svo-pack" "$work/n64.svol" -q -o "$work/n64.svo" >/dev/null
# A box whose far x face is x = 128, a NanoVDB internal node's edge: rays entering there
# start in an empty 128^3 slot and must descend two levels at once (a bug this test found).
"$bin/svo-gen" --dims 128,48,40 -q -o "$work/b128.svol"
"$bin/svo-gen" --import "$work/b128.svol" -q -o "$work/b128.vdb"
"$bin/svo-pack" "$work/b128.svol" -q -o "$work/b128.svo" >/dev/null
if ! "$bin/svo-view" --headless --gpu --size 8x8 --stats "$work/gl.json" "$work/n64.svo" >"$work/gl.log" 2>&1; then
    if [ "${SVO_TEST_ALLOW_NO_GL:-0}" = 1 ]; then
        echo "test_peers: no headless OpenGL ($(tail -n 1 "$work/gl.log")): GLSL peer skipped"
        gl=0
    else
        echo "test_peers: FAIL: no headless OpenGL: $(tail -n 1 "$work/gl.log")" >&2
        exit 1
    fi
fi

fails=0
# agree NAME REF.pfm GOT.pfm: prints the figures, counts a failure. With rays stopping at
# ln 1000 both sides are clamped there (past it, how far a ray got is float rounding).
agree() {
    clamp=6.907755278982137
    [ "$stop" = --no-ray-stop ] && clamp=1e30
    if r=$("$bin/svo-accuracy" agree "$2" "$3" --max-rel 1e-2 --mean-rel 1e-4 --clamp $clamp); then
        echo "  ok   $1: compared,max_rel,mean_rel,max_abs,i,j,ref,got = $r"
    else
        echo "  FAIL $1: $r" >&2
        fails=$((fails + 1))
    fi
}

# case NAME SVO VDB SIZE SIGMA STOP CAMERA...: svo-view --cpu and GL, both peers, compared.
case_() {
    name=$1 svo=$2 vdb=$3 size=$4 sigma=$5 stop=$6
    shift 6
    common="--size $size --sigma-scale $sigma $stop $*"
    # shellcheck disable=SC2086
    "$bin/svo-view" --headless --lighting absorb --cpu --world-units --volume-only $common \
        --optical-depth "$work/$name.cpu.pfm" "$svo"
    # shellcheck disable=SC2086
    "$bin/bench_nanovdb" "$vdb" --frames 1 $common --optical-depth "$work/$name.nano.pfm" >/dev/null
    agree "$name: bench_nanovdb vs svo-view --cpu" "$work/$name.cpu.pfm" "$work/$name.nano.pfm"
    if [ $gl = 1 ]; then
        # shellcheck disable=SC2086
        "$bin/svo-view" --headless --lighting absorb --gpu --world-units --volume-only $common \
            --optical-depth "$work/$name.gl.pfm" "$svo"
        # shellcheck disable=SC2086
        "$bin/bench_pnanovdb" "$vdb" --frames 1 $common --optical-depth "$work/$name.pnano.pfm" >/dev/null
        agree "$name: bench_pnanovdb vs svo-view (GL octree)" "$work/$name.gl.pfm" "$work/$name.pnano.pfm"
    fi
}

echo "test_peers: 64^3 thesis noise (voxel 1, box 0..64)"
for stop in "" --no-ray-stop; do
    tag=${stop:+-nostop}
    case_ "oblique$tag" "$work/n64.svo" "$work/n64.vdb" 96x72 2e-3 "$stop" \
        --eye 110,85,150 --target 32,30,31 --fov 40
    case_ "axis$tag" "$work/n64.svo" "$work/n64.vdb" 65x49 2e-3 "$stop" \
        --eye 32.3,31.7,140 --target 32.3,31.7,0 --fov 35
    case_ "inside$tag" "$work/n64.svo" "$work/n64.vdb" 64x48 2e-3 "$stop" \
        --eye 20.2,40.1,30.3 --target 60,10,70 --fov 70
done

echo "test_peers: 128x48x40 thesis noise (box 0..128 in x)"
case_ "node-edge" "$work/b128.svo" "$work/b128.vdb" 96x72 2e-3 "" \
    --eye 230,80,110 --target 64,24,20 --fov 40

# The comparison must see a wrong camera: the eye 0.1 voxel off.
"$bin/bench_nanovdb" "$work/n64.vdb" --frames 1 --size 96x72 --sigma-scale 2e-3 \
    --eye 110.1,85,150 --target 32,30,31 --fov 40 --optical-depth "$work/off.pfm" >/dev/null
if "$bin/svo-accuracy" agree "$work/oblique.cpu.pfm" "$work/off.pfm" --max-rel 1e-2 --mean-rel 1e-4 \
    >/dev/null 2>&1; then
    echo "  FAIL the comparison does not notice an eye moved by 0.1 voxel" >&2
    fails=$((fails + 1))
else
    echo "  ok   an eye moved by 0.1 voxel fails the comparison"
fi

smoke="$src/../shared/testdata/vdb/smoke_000002.vdb"
if [ -f "$smoke" ]; then
    echo "test_peers: $smoke (71,983 voxels, voxel 0.133)"
    "$bin/svo-pack" "$smoke" -q -o "$work/s2.svo" >/dev/null
    case_ smoke2 "$work/s2.svo" "$smoke" 96x72 0.52 "" \
        --eye 15.29,6.85,31.40 --target 0,0,4.01 --fov 45
    case_ smoke2-nostop "$work/s2.svo" "$smoke" 96x72 5.2 --no-ray-stop \
        --eye 15.29,6.85,31.40 --target 0,0,4.01 --fov 45
else
    echo "test_peers: $smoke absent: that asset skipped"
fi

if [ $fails -ne 0 ]; then
    echo "test_peers: $fails comparison(s) failed" >&2
    exit 1
fi
echo "test_peers: all comparisons agree"
