#!/bin/sh
# tests/test_batch_make.sh - tools/batch.mk (GNU make) on small manifests.
# Every output is checked against the tools run by hand with the same options (svo-gen,
# svo-pack, svo-view --cpu), and the summary's figures against the tools' own reports:
# a parallel run builds everything; a rerun touches nothing; a changed line (or a newer
# .vdb input) rebuilds only that asset and only from the stage that changed; a failing
# line fails alone with its message; a syntax error builds nothing; a run killed midway
# leaves no half file and a rerun finishes with the same bytes.
set -u
src="${SVO_SOURCE_DIR:-$(cd "$(dirname "$0")/.." && pwd)}"
bin="${SVO_BINARY_DIR:-$src/build}/bin"
for t in svo-gen svo-pack svo-view; do
    [ -x "$bin/$t" ] || { echo "SKIP: $bin/$t not built"; exit 77; }
done
command -v make >/dev/null || { echo "SKIP: no make"; exit 77; }
work=$(mktemp -d "${TMPDIR:-/tmp}/test_batch_make.XXXXXX") || exit 1
trap 'rm -rf "$work"' EXIT
out="$work/out"
fails=0
ok() { echo "ok   $*"; }
bad() { echo "FAIL $*"; fails=$((fails + 1)); }
check() { # check DESCRIPTION COMMAND...
    d=$1; shift
    if "$@"; then ok "$d"; else bad "$d"; fi
}
# batch [make args]: the pipeline, bounded in time; output in $work/log, status in $rc.
batch() {
    timeout 120 make -f "$src/tools/batch.mk" MANIFEST="$work/m.manifest" OUT="$out" BIN="$bin" "$@" \
        >"$work/log" 2>&1
    rc=$?
}
# ref NAME GEN-OPTS -- PACK-OPTS -- VIEW-OPTS: the asset made by hand in $work/ref.
ref() {
    n=$1; shift; g=""; p=""; v=""
    while [ $# -gt 0 ] && [ "$1" != -- ]; do g="$g $1"; shift; done; [ $# -gt 0 ] && shift
    while [ $# -gt 0 ] && [ "$1" != -- ]; do p="$p $1"; shift; done; [ $# -gt 0 ] && shift
    v="$*"
    mkdir -p "$work/ref"
    # shellcheck disable=SC2086
    "$bin/svo-gen" $g -o "$work/ref/$n.svol" --quiet --json >"$work/ref/$n.gen.json" &&
        "$bin/svo-pack" "$work/ref/$n.svol" -o "$work/ref/$n.svo" $p --quiet --json >"$work/ref/$n.pack.json" &&
        "$bin/svo-view" --headless --cpu --size 160x120 $v --screenshot "$work/ref/$n.png" "$work/ref/$n.svo" \
            >/dev/null 2>&1 || { echo "FAIL reference run of $n"; exit 1; }
}
same() { # same NAME: the pipeline's NAME.svol, .svo and .png are the reference's bytes
    for e in svol svo png; do cmp -s "$out/$1.$e" "$work/ref/$1.$e" || return 1; done
}
jget() { sed -n "s/.*\"$1\": *\([^,}]*\).*/\1/p" "$2" | head -n 1; }
csv() { awk -F, -v n="$1" -v c="$2" 'NR == 1 { for (i = 1; i <= NF; i++) col[$i] = i; next }
        $1 == n { print $col[c] }' "$out/summary.csv"; }
# same_number A B: both are whole numbers and equal (two empty fields are not).
same_number() { case "$1$2" in *[!0-9]* | "") return 1 ;; esac; [ "$1" -eq "$2" ]; }
stamp() { touch "$work/mark"; sleep 0.05; } # files written after it are -newer
changed() { find "$out" -type f -newer "$work/mark" ! -name summary.csv ! -name summary.json ! -name assets.mk | sort; }

cat >"$work/m.manifest" <<'EOF'
# four small assets
a: gen --res 32 --seed 1 --threshold 180
b: gen --res 32 --seed 2 --threshold 180 | pack --tolerance 2
c: gen --dims 48,32,40 --seed 3 --threshold 200 | pack --max-depth 4 | view --size 64x48 --up +z

d: gen --res 40 --seed 4 --threshold 170 --offset 100,0,0
EOF
ref a --res 32 --seed 1 --threshold 180
ref b --res 32 --seed 2 --threshold 180 -- --tolerance 2
ref c --dims 48,32,40 --seed 3 --threshold 200 -- --max-depth 4 -- --size 64x48 --up +z
ref d --res 40 --seed 4 --threshold 170 --offset 100,0,0

# 1. A parallel run builds all four, each the same bytes as by hand.
batch -j2
check "make -j2 exits 0 (rc $rc)" [ $rc -eq 0 ]
for n in a b c d; do check "$n: .svol .svo .png are the tools' bytes" same $n; done
# The view stage's --up reaches svo-view: c's thumbnail is not the unturned one.
"$bin/svo-view" --headless --cpu --size 64x48 --screenshot "$work/ref/c-y.png" "$work/ref/c.svo" >/dev/null 2>&1
check "c: view --up +z turns the thumbnail" sh -c '! cmp -s "$1" "$2"' _ "$out/c.png" "$work/ref/c-y.png"
for n in a b c d; do
    g="$work/ref/$n.gen.json" p="$work/ref/$n.pack.json"
    vox=$(jget voxels "$p") sk=$(jget empty_voxels "$p")
    check "$n: summary voxels $(csv $n voxels) = svo-gen's $(jget voxels "$g")" same_number "$(csv $n voxels)" "$(jget voxels "$g")"
    check "$n: summary active $(csv $n active) = svo-gen's $(jget active_voxels "$g")" same_number "$(csv $n active)" "$(jget active_voxels "$g")"
    check "$n: summary array_bytes $(csv $n array_bytes) = svo-pack's $(jget array_bytes "$p")" same_number "$(csv $n array_bytes)" "$(jget array_bytes "$p")"
    check "$n: summary svo_bytes = the file's size" same_number "$(csv $n svo_bytes)" "$(stat -c %s "$work/ref/$n.svo")"
    check "$n: empty_share $(csv $n empty_share) = $sk/$vox" \
        awk -v e="$(csv $n empty_share)" -v s="$sk" -v v="$vox" 'BEGIN { d = e - s / v
            exit !(e ~ /^[0-9.e+-]+$/ && s ~ /^[0-9]+$/ && v > 0 && d < 1e-6 && d > -1e-6) }'
    check "$n: status ok, times given" awk -F, -v n=$n '$1 == n { exit !($2 == "ok" && $14 > 0 && $15 > 0 && $16 > 0) }' "$out/summary.csv"
    check "$n: summary.json has its record" grep -q "\"name\": \"$n\", \"source\": \"gen\".*\"array_bytes\": $(jget array_bytes "$p"),.*\"status\": \"ok\"" "$out/summary.json"
done
check "summary.csv: a header and 4 rows" [ "$(wc -l <"$out/summary.csv")" -eq 5 ]
check "summary.json: 4 records" [ "$(grep -c '"status": "ok"' "$out/summary.json")" -eq 4 ]
check "no temporary file left" [ -z "$(find "$out" -name '*.tmp*')" ]

# 2. A rerun does nothing: make -q says up to date, and no file changes.
stamp
batch -j2
check "rerun exits 0 and prints nothing (got: $(head -c 200 "$work/log"))" [ $rc -eq 0 ] && [ ! -s "$work/log" ]
check "rerun changed no file" [ -z "$(find "$out" -type f -newer "$work/mark")" ]
batch -q
check "make -q: up to date (rc $rc)" [ $rc -eq 0 ]

# 3. A changed line rebuilds that asset only; a changed pack stage keeps the volume.
stamp
sed -i 's/--seed 2 --threshold 180/--seed 5 --threshold 180/' "$work/m.manifest"
ref b --res 32 --seed 5 --threshold 180 -- --tolerance 2
batch -j2
check "changed line: exit 0" [ $rc -eq 0 ]
check "changed line: only b rebuilt (changed: $(changed | xargs -n1 basename 2>/dev/null | tr '\n' ' '))" \
    [ -z "$(changed | grep -v "/b\.[a-z.]*$")" ] && [ -n "$(changed | grep "/b\.svol$")" ]
check "changed line: b is the new seed's bytes" same b
stamp
sed -i 's/| pack --tolerance 2/| pack --tolerance 3/' "$work/m.manifest"
ref b --res 32 --seed 5 --threshold 180 -- --tolerance 3
batch -j2
check "changed pack: gen not rerun" [ -z "$(changed | grep '\.svol$\|gen\.json$')" ] && ! grep -q 'gen   b' "$work/log"
check "changed pack: b.svo and b.png rebuilt, others untouched" \
    [ "$(changed | grep -c '/b\.svo$\|/b\.png$')" -eq 2 ] && [ -z "$(changed | grep -v "/b\.[a-z.]*$")" ]
check "changed pack: b is the new tolerance's bytes" same b

# 4. A newer input rebuilds the asset that imports it (a .vdb that svo-gen writes).
if "$bin/svo-gen" --res 24 --seed 7 --threshold 150 -o "$work/in.vdb" --quiet 2>/dev/null; then
    echo "e: import $work/in.vdb | pack --tolerance 1" >>"$work/m.manifest"
    batch -j2
    check "import: exit 0 ($(tail -n 1 "$work/log"))" [ $rc -eq 0 ]
    "$bin/svo-pack" "$work/in.vdb" -o "$work/ref/e.svo" --tolerance 1 --quiet
    check "import: e.svo is the bytes of svo-pack IN.vdb (no .svol between)" cmp -s "$out/e.svo" "$work/ref/e.svo"
    stamp
    touch "$work/in.vdb"
    batch -j2
    check "touched input: exit 0" [ $rc -eq 0 ]
    check "touched input: only e rebuilt" [ -n "$(changed | grep '/e\.svol$')" ] && [ -z "$(changed | grep -v "/e\.[a-z.]*$")" ]
    check "touched input: same bytes" cmp -s "$out/e.svo" "$work/ref/e.svo"
    stamp
    rm "$work/in.vdb"
    batch -j2
    check "input gone: fails, naming the file" [ $rc -ne 0 ] && grep -q "e: import failed: .*in.vdb" "$work/log"
    check "input gone: e's stale outputs removed" [ ! -e "$out/e.svo" ] && [ ! -e "$out/e.svol" ] && [ ! -e "$out/e.png" ]
    sed -i '/^e: /d' "$work/m.manifest"
else
    echo "skip the .vdb input part: this svo-gen cannot write .vdb (built without OpenVDB)"
fi

# 5. Failing lines fail alone, with the tool's message in make's output and the summary.
stamp
cat >>"$work/m.manifest" <<'EOF'
badgen: gen --res 32 --no-such-option
badpack: gen --res 32 --seed 9 | pack --tolerance -1
EOF
batch -j2
check "failing lines: make exits non-zero" [ $rc -ne 0 ]
# The messages the tools print for these options, run by hand.
mgen=$("$bin/svo-gen" --res 32 --no-such-option -o "$work/x.svol" 2>&1 | grep -v '^[[:space:]]*$' | tail -n 1)
mpack=$("$bin/svo-pack" "$work/ref/a.svol" -o "$work/x.svo" --tolerance -1 2>&1 | grep -v '^[[:space:]]*$' | tail -n 1)
check "the tools print a message for the bad options" [ -n "$mgen" ] && [ -n "$mpack" ]
check "failing gen: svo-gen's message in make's output ($mgen)" \
    grep -qF "m.manifest:7: badgen: gen failed: $mgen" "$work/log"
check "failing pack: svo-pack's message in make's output ($mpack)" \
    grep -qF "m.manifest:8: badpack: pack failed: $mpack" "$work/log"
check "failing lines: the others untouched" [ -z "$(changed | grep -v '/bad')" ]
check "failing gen: no badgen output" [ ! -e "$out/badgen.svol" ] && [ ! -e "$out/badgen.svo" ]
check "failing pack: no badpack.svo" [ ! -e "$out/badpack.svo" ]
check "summary: badgen failed with the message" [ "$(csv badgen status)" = failed ] && grep -qF "badgen: gen failed: $mgen" "$out/summary.csv"
check "summary: badpack failed" [ "$(csv badpack status)" = failed ]
check "summary: the others ok" [ "$(grep -c ',ok,' "$out/summary.csv")" -eq 4 ]
check "summary.json: 2 failed records" [ "$(grep -c '"status": "failed"' "$out/summary.json")" -eq 2 ]
for n in a b c d; do check "$n still the reference bytes" same $n; done
sed -i '/^bad/d' "$work/m.manifest"
batch -j2
check "failing lines removed: exit 0" [ $rc -eq 0 ] && [ "$(grep -c ',ok,' "$out/summary.csv")" -eq 4 ] &&
    [ "$(wc -l <"$out/summary.csv")" -eq 5 ]

# 6. A manifest error: a message naming the line, nothing built.
cp "$work/m.manifest" "$work/good.manifest"
printf 'x: gen --res 16\nx: gen --res 8\ny gen --res 8\nz: gen --res 8 `rm -rf /`\nw: pack\n' >>"$work/m.manifest"
stamp
batch -j2
check "manifest errors: exit non-zero" [ $rc -ne 0 ]
check "manifest errors: duplicate name named" grep -q 'm.manifest:8: asset "x" already named on line 7' "$work/log"
check "manifest errors: missing colon named" grep -q 'm.manifest:9: expected NAME: gen|import' "$work/log"
check "manifest errors: shell character refused" grep -q 'm.manifest:10: z: character "`" not allowed' "$work/log"
check "manifest errors: bad first stage named" grep -q 'm.manifest:11: w: the first stage is gen or import' "$work/log"
check "manifest errors: nothing built" [ ! -e "$out/x.svol" ] && [ -z "$(changed)" ]
cp "$work/good.manifest" "$work/m.manifest"

# 7. The example manifests: the seed sweep is valid; the .vdb folder one converts the
# shared real files (when they are there), each .svo the bytes of svo-pack IN.vdb.
check "examples/seed-sweep.manifest: 6 assets" \
    [ "$(sh "$src/tools/batch-asset.sh" check "$src/examples/seed-sweep.manifest" | wc -l)" -eq 6 ]
vdbdir="$src/../shared/testdata/vdb"
if [ -f "$vdbdir/smoke_000002.vdb" ] && [ -f "$vdbdir/densityAndHeat.vdb" ] && [ -f "$vdbdir/grid0.vdb" ]; then
    timeout 120 make -f "$src/tools/batch.mk" MANIFEST="$src/examples/vdb-folder.manifest" OUT="$work/vdb" \
        BIN="$bin" -j2 >"$work/log" 2>&1
    check "vdb-folder example: exit 0 ($(tail -n 1 "$work/log"))" [ $? -eq 0 ]
    for c in "density-and-heat densityAndHeat --grid density" "heat densityAndHeat --grid heat" \
             "smoke2 smoke_000002" "smoke2-lod5 smoke_000002 --max-depth 5" "grid0 grid0 --fix-nonfinite"; do
        set -- $c
        n=$1 f=$2; shift 2
        "$bin/svo-pack" "$vdbdir/$f.vdb" -o "$work/ref/$n.svo" "$@" --quiet
        check "vdb-folder example: $n.svo = svo-pack $f.vdb $*" cmp -s "$work/vdb/$n.svo" "$work/ref/$n.svo"
    done
    # Blender's z-up smoke: the manifest's "view --up +z" gives the upright thumbnail.
    "$bin/svo-view" --headless --cpu --size 160x120 --up +z --screenshot "$work/ref/smoke2.png" \
        "$work/ref/smoke2.svo" >/dev/null 2>&1
    check "vdb-folder example: smoke2.png is svo-view --up +z's" cmp -s "$work/vdb/smoke2.png" "$work/ref/smoke2.png"
else
    echo "skip the vdb-folder example: $vdbdir absent"
fi

# 8. Killed midway (SIGTERM to make and its children, as Ctrl-C or scancel do): no half
# file, and a rerun finishes the rest with the same bytes as the uninterrupted runs.
full="$out"
out="$work/killed"
setsid make -f "$src/tools/batch.mk" MANIFEST="$work/m.manifest" OUT="$out" BIN="$bin" -j2 >"$work/log" 2>&1 &
pid=$!
n=0
while [ $n -lt 400 ] && [ -z "$(find "$out" -maxdepth 1 -name '*.svol' 2>/dev/null)" ]; do sleep 0.02; n=$((n + 1)); done
kill -TERM "-$pid" 2>/dev/null
wait $pid
killed_rc=$?
built=$(find "$out" -maxdepth 1 -name '*.png' 2>/dev/null | wc -l)
echo "     killed with $built of 4 thumbnails made (make exit $killed_rc)"
check "killed: make stopped before the end" [ "$built" -lt 4 ] && [ ! -e "$out/summary.csv" ]
half=""
for f in "$out"/*.svo "$out"/*.svol; do
    [ -e "$f" ] || continue
    "$bin/svo-info" "$f" >/dev/null 2>&1 || half="$half $f"
done
check "killed: every .svol/.svo left is whole (svo-info)$half" [ -z "$half" ]
check "killed: no temporary file left ($(find "$out" -name '*.tmp*' | xargs -n1 basename 2>/dev/null | tr '\n' ' '))" \
    [ -z "$(find "$out" -name '*.tmp*')" ]
batch -j2
check "rerun after kill: exit 0" [ $rc -eq 0 ]
for n in a b c d; do
    check "rerun after kill: $n the tools' bytes" same $n
    check "rerun after kill: $n.json the first run's" cmp -s "$out/$n.json" "$full/$n.json"
done
check "rerun after kill: summary without times the same" \
    [ "$(cut -d, -f1-13 "$out/summary.csv")" = "$(cut -d, -f1-13 "$full/summary.csv")" ]
out="$full"

if [ $fails -ne 0 ]; then
    echo "$fails check(s) failed; the last make output:"
    cat "$work/log"
    exit 1
fi
echo "all checks passed"
