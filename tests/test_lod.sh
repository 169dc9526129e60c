#!/bin/sh
# test_lod.sh - svo-view --lod (issue 16's level of detail) as a user runs it: the thesis
# noise at 64^3 seen from 4x the default camera distance (voxels smaller than pixels), its
# optical depth with --lod 1 against svo-accuracy's exact references in double: the mean of
# 4 x 4 rays per pixel (what a pixel covers) and one ray per pixel. The level-of-detail image
# must be closer to the first than the exact image is, and differ from the second (it is not
# the exact image); the exact image must match the one-ray reference. The same for the lit
# smoke (its cache and shadow rays) against svo-accuracy lit --supersample 4. GL (llvmpipe)
# and --cpu must agree (one shader source). Refusals: a bad F, and the mode and traversal
# --lod does not have. The traversal itself is checked against block means in
# test_traverse_header.
set -u
bin="$SVO_BINARY_DIR/bin"
fails=0
ok() { echo "ok   $*"; }
# less A B F: A < F x B, both numbers (an empty or other value fails the check).
less() {
    awk -v a="$1" -v b="$2" -v f="$3" 'BEGIN { n = "^[-+]?[0-9.]+([eE][-+]?[0-9]+)?$"
        exit !(a ~ n && b ~ n && a + 0 < f * b) }'
}
bad() { echo "FAIL $*"; fails=$((fails + 1)); }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
view="$bin/svo-view"
acc="$bin/svo-accuracy"
for t in svo-gen svo-pack svo-view svo-accuracy; do
    [ -x "$bin/$t" ] || { echo "test_lod: skipped: $bin/$t not built"; exit 77; }
done
"$bin/svo-gen" --res 64 -o "$tmp/n.svol" -q && "$bin/svo-pack" -q "$tmp/n.svol" -o "$tmp/n.svo" ||
    { echo "FAIL making the asset"; exit 1; }
size=160x120
base="--headless --lighting absorb --no-shadows --size $size"

# The default camera, moved back along its own line to 4x its distance.
"$view" $base --cpu --json "$tmp/n.svo" >"$tmp/d.json" 2>/dev/null || { echo "FAIL default camera"; exit 1; }
cam=$(sed -n 's/.*"eye": \[\([^]]*\)\], "target": \[\([^]]*\)\].*/\1 \2/p' "$tmp/d.json" | tr -d ,)
set -- $cam
eye=$(awk -v ex="$1" -v ey="$2" -v ez="$3" -v tx="$4" -v ty="$5" -v tz="$6" \
    'BEGIN { printf "%.17g,%.17g,%.17g", tx + 4 * (ex - tx), ty + 4 * (ey - ty), tz + 4 * (ez - tz) }')
target="$4,$5,$6"
cam="--eye $eye --target $target"

"$acc" ref "$tmp/n.svo" --size $size $cam --supersample 4 -o "$tmp/r4.pfm" &&
    "$acc" ref "$tmp/n.svo" --size $size $cam -o "$tmp/r1.pfm" || { echo "FAIL references"; exit 1; }
"$view" $base --cpu $cam --sigma-scale 1e-30 --screenshot "$tmp/behind.png" "$tmp/n.svo" 2>/dev/null
for l in 0 1; do
    "$view" $base --cpu $cam --lod $l --optical-depth "$tmp/c$l.pfm" --json "$tmp/n.svo" >"$tmp/c$l.json" 2>"$tmp/c$l.err" ||
        bad "--cpu --lod $l: $(cat "$tmp/c$l.err")"
done
grep -q '"lod": 1' "$tmp/c1.json" && ! grep -q '"lod"' "$tmp/c0.json" && ok "the report names --lod" ||
    bad "the report's lod key"
# mean |tau - ref| (svo-accuracy compare's first field)
err() { "$acc" compare "$1" "$2" "$tmp/behind.png" | cut -d, -f1; }
e0=$(err "$tmp/r4.pfm" "$tmp/c0.pfm") e1=$(err "$tmp/r4.pfm" "$tmp/c1.pfm")
x0=$(err "$tmp/r1.pfm" "$tmp/c0.pfm") x1=$(err "$tmp/r1.pfm" "$tmp/c1.pfm")
echo "mean |tau error| against 4x4 rays: exact $e0, --lod 1 $e1; against one ray: exact $x0, --lod 1 $x1"
less "$e1" "$e0" 0.8 && ok "--lod 1 is closer to the 4x4 reference" ||
    bad "--lod 1 ($e1) not closer than 0.8 x exact ($e0) to the 4x4 reference"
less "$x0" 1e-5 1 && ok "exact matches the one-ray reference" ||
    bad "exact image off the one-ray reference by $x0"
less "$x0" "$x1" 0.1 && less 1e-6 "$x1" 1 && ok "--lod 1 is not the exact image" ||
    bad "--lod 1 equals the exact image ($x1 vs $x0)"

# GL: the SVO_LOD program against the C build of the same source.
if "$view" $base --gpu $cam --lod 1 --optical-depth "$tmp/g1.pfm" "$tmp/n.svo" 2>"$tmp/g.err"; then
    "$acc" agree "$tmp/c1.pfm" "$tmp/g1.pfm" --max-rel 1e-4 >"$tmp/agree.txt" &&
        ok "GL and --cpu agree with --lod 1: $(cat "$tmp/agree.txt")" ||
        bad "GL and --cpu disagree with --lod 1: $(cat "$tmp/agree.txt")"
elif [ "${SVO_TEST_ALLOW_NO_GL:-0}" = 1 ]; then
    echo "skip GL part: $(cat "$tmp/g.err")"
else
    bad "GL --lod 1: $(cat "$tmp/g.err")"
fi

# The lit smoke (scatter, volume only, whole rays, as svo-accuracy lit has it) with its
# cache and with shadow rays: --lod 1 closer than exact to the mean radiance of 4 x 4 rays
# per pixel, GL = --cpu.
lit="--headless --volume-only --no-ray-stop --size $size $cam"
"$acc" lit "$tmp/n.svo" --size $size $cam --supersample 4 -o "$tmp/l4.pfm" ||
    { echo "FAIL the lit reference"; exit 1; }
for sh in cache ray; do
    for l in 0 1; do
        "$view" $lit --cpu --shadows $sh --lod $l --radiance "$tmp/lc$l.pfm" "$tmp/n.svo" 2>"$tmp/e.txt" ||
            bad "lit --cpu --shadows $sh --lod $l: $(cat "$tmp/e.txt")"
    done
    m0=$("$acc" lit-compare "$tmp/l4.pfm" "$tmp/lc0.pfm" | cut -d, -f1)
    m1=$("$acc" lit-compare "$tmp/l4.pfm" "$tmp/lc1.pfm" | cut -d, -f1)
    echo "lit, shadows $sh: mean |colour error| against 4x4 rays: exact $m0, --lod 1 $m1"
    less "$m1" "$m0" 0.8 && ok "lit $sh: --lod 1 closer to the 4x4 reference" ||
        bad "lit $sh: --lod 1 ($m1) not closer than 0.8 x exact ($m0)"
    if "$view" $lit --gpu --shadows $sh --lod 1 --radiance "$tmp/lg1.pfm" "$tmp/n.svo" 2>"$tmp/g.err"; then
        x=$("$acc" lit-compare "$tmp/lc1.pfm" "$tmp/lg1.pfm" | cut -d, -f2)
        less "$x" 1e-4 1 && ok "lit $sh: GL and --cpu agree with --lod 1 (max $x)" ||
            bad "lit $sh: GL and --cpu differ by $x with --lod 1"
    elif [ "${SVO_TEST_ALLOW_NO_GL:-0}" != 1 ]; then
        bad "GL lit --lod 1: $(cat "$tmp/g.err")"
    fi
done

# Refusals: exit 2, one line naming --lod, nothing written.
refuse() {
    rm -f "$tmp/x.png"
    "$view" --headless --size 8x8 --screenshot "$tmp/x.png" "$@" "$tmp/n.svo" >"$tmp/o.txt" 2>"$tmp/e.txt"
    rc=$?
    if [ $rc = 2 ] && [ "$(wc -l <"$tmp/e.txt")" = 1 ] && grep -q -- '--lod' "$tmp/e.txt" && [ ! -e "$tmp/x.png" ]; then
        ok "refused $*: $(cat "$tmp/e.txt")"
    else
        bad "$* gave exit $rc: $(cat "$tmp/e.txt")"
    fi
}
refuse --lighting absorb --lod -1
refuse --lighting absorb --lod nan
refuse --lighting absorb --lod 1e7
refuse --lighting absorb --lod x
refuse --lod 1 --mode texture
refuse --lighting absorb --lod 1 --traversal revelles
[ $fails = 0 ] && echo "test_lod: all passed" || echo "test_lod: $fails failed"
[ $fails = 0 ]
