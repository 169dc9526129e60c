#!/bin/sh
# test_import_cli.sh - svo-gen --import and .vdb export on the command line, checked against
# OpenVDB's own vdb_print (an independent reader): voxel counts, bounds, grid class, the
# transform, round trips .svol -> .vdb -> .svol and .svo -> .vdb, usage and runtime errors,
# and the shared real files (that part is skipped when ../shared/testdata/vdb is absent).
bin="${SVO_BINARY_DIR:?}/bin"
src="${SVO_SOURCE_DIR:?}"
for t in svo-gen svo-pack svo-info; do
    [ -x "$bin/$t" ] || { echo "test_import_cli: skipped: $bin/$t not built"; exit 77; }
done
tmp=$(mktemp -d "${TMPDIR:-/tmp}/svo-import-cli-XXXXXX") || exit 1
fails=0
checks=0
fail() { echo "test_import_cli: FAIL: $*"; fails=$((fails + 1)); }

# expect RC WORD CMD...: exit status RC, exactly one line on stderr, naming WORD.
expect() {
    want=$1 word=$2
    shift 2
    checks=$((checks + 1))
    "$bin/$@" >"$tmp/out" 2>"$tmp/err"
    rc=$?
    if [ $rc -ne "$want" ]; then
        fail "'$*' exited $rc, wanted $want: $(cat "$tmp/err")"
    elif [ "$(wc -l <"$tmp/err")" -ne 1 ]; then
        fail "'$*' printed $(wc -l <"$tmp/err") lines on stderr: $(cat "$tmp/err")"
    elif ! grep -q -e "$word" "$tmp/err"; then
        fail "'$*': message does not name '$word': $(cat "$tmp/err")"
    fi
}

# json_field FILE NAME: the number of the one "NAME": in a one-line JSON report.
json_field() { sed -n "s/.*\"$2\": *\([-0-9.e+]*\).*/\1/p" "$1" | head -n 1; }
# jqe FILE TEST [jq options]: FILE satisfies the jq expression TEST (docs/json.md); the
# --json checks need jq, an independent JSON parser, and are skipped without it.
have_jq=0
command -v jq >/dev/null 2>&1 && have_jq=1
jqe() {
    _jf=$1 _jt=$2
    shift 2
    [ $have_jq -eq 1 ] || return 0
    checks=$((checks + 1))
    jq -e "$@" "$_jt" "$_jf" >/dev/null 2>"$tmp/jq.err" || fail "$(basename "$_jf"): not $_jt: $(cat "$_jf" "$tmp/jq.err")"
}

# vdb_voxels FILE: "Number of active voxels" as vdb_print -l prints it, digits only.
vdb_voxels() { vdb_print -l "$1" | sed -n 's/.*Number of active voxels: *//p' | tr -d ', ' | head -n 1; }

# --- usage errors (exit 2, one line, naming the option) ---------------------------------
"$bin/svo-gen" --res 20 --seed 4 --threshold 200 -q -o "$tmp/a.svol" || fail "noise run failed"
expect 2 "--res" svo-gen --import "$tmp/a.svol" --res 8 -o "$tmp/x.svol"
expect 2 "--seed" svo-gen --import "$tmp/a.svol" --seed 3 -o "$tmp/x.svol"
expect 2 "--import" svo-gen --res 8 --grid density -o "$tmp/x.svol"
expect 2 ".vdb inputs only" svo-gen --import "$tmp/a.svol" --grid density -o "$tmp/x.svol"
expect 2 "overwrite" svo-gen --import "$tmp/a.svol" -o "$tmp/a.svol"
expect 2 ".vdb" svo-gen --import "$tmp/a.svol" -o "$tmp/x.png"
expect 2 "--import" svo-gen --import
expect 1 "nosuch.vdb" svo-gen --import "$tmp/nosuch.vdb" -o "$tmp/x.svol"
printf 'not a volume at all' >"$tmp/junk.vdb"
expect 1 "junk.vdb" svo-gen --import "$tmp/junk.vdb" -o "$tmp/x.svol"
checks=$((checks + 1))
[ -e "$tmp/x.svol" ] && fail "a failed import left $tmp/x.svol"
expect 1 "svo-gen: $tmp/nosuch.vdb: No such file or directory" svo-gen --import "$tmp/nosuch.vdb" -o "$tmp/x.svol"
# A NanoVDB file (by its magic): not read; convert it, then import the .vdb.
printf 'NanoVDB0\0\0\0\0\0\0\0\0' >"$tmp/t.nvdb"
expect 1 "svo-gen: $tmp/t.nvdb: a NanoVDB file, which these tools do not read; convert it to .vdb first (nanovdb_convert $tmp/t.nvdb $tmp/t.vdb, from OpenVDB's NanoVDB tools), then: svo-gen --import $tmp/t.vdb -o $tmp/x.svol" \
    svo-gen --import "$tmp/t.nvdb" -o "$tmp/x.svol"

if ! command -v vdb_print >/dev/null 2>&1; then
    echo "test_import_cli: vdb_print (libopenvdb-tools) missing: the OpenVDB cross-checks are skipped"
    echo "test_import_cli: $checks checks, $fails failed"
    [ $fails -eq 0 ] && rm -rf "$tmp"
    [ $fails -eq 0 ] && exit 77
    exit 1
fi

# --- the sandbox's options: the same bytes in process, sizes with suffixes, refusals ------
"$bin/svo-gen" --res 24 --seed 4 --threshold 120 -q -o "$tmp/s.vdb" || fail "noise to s.vdb failed"
"$bin/svo-pack" -q "$tmp/s.vdb" -o "$tmp/s.svo" || fail "svo-pack s.vdb failed"
"$bin/svo-pack" -q --no-sandbox "$tmp/s.vdb" -o "$tmp/n4.svo" || fail "svo-pack --no-sandbox failed"
cmp -s "$tmp/s.svo" "$tmp/n4.svo" || fail "svo-pack --no-sandbox differs from the sandboxed read"
"$bin/svo-gen" --import "$tmp/s.vdb" --max-memory 1GiB -q -o "$tmp/n5.svol" ||
    fail "svo-gen --max-memory 1GiB failed"
"$bin/svo-info" --no-sandbox "$tmp/s.vdb" >"$tmp/in-process.txt" || fail "svo-info --no-sandbox failed"
"$bin/svo-info" --max-memory 256M "$tmp/s.vdb" >"$tmp/sandboxed.txt" || fail "svo-info --max-memory failed"
cmp -s "$tmp/in-process.txt" "$tmp/sandboxed.txt" || fail "svo-info lists differently without the sandbox"
expect 2 "--max-memory: '12X' is not a size" svo-pack --max-memory 12X "$tmp/s.vdb" -o "$tmp/x.svo"
expect 2 "--max-memory: 1M is out of range" svo-gen --import "$tmp/s.vdb" --max-memory 1M -o "$tmp/x.svol"
expect 2 "--max-memory: '-5G' is not a size" svo-info --max-memory -5G "$tmp/s.vdb"
expect 2 "--no-sandbox and --max-memory need --import" svo-gen --res 8 --no-sandbox -o "$tmp/x.svol"
# The OpenVDB module missing: each tool names the file and the module, exit 1.
nomod=/nonexistent/libsvo_vdb_openvdb.so
for t in "svo-pack $tmp/s.vdb -o $tmp/x.svo" "svo-pack --no-sandbox $tmp/s.vdb -o $tmp/x.svo" \
         "svo-gen --import $tmp/s.vdb -o $tmp/x.svol" "svo-info $tmp/s.vdb" "svo-gen --res 8 -o $tmp/x.vdb"; do
    # shellcheck disable=SC2086
    SVO_VDB_MODULE=$nomod expect 1 "x*\.vdb: cannot load the OpenVDB module: $nomod" $t
done
[ ! -e "$tmp/x.svo" ] && [ ! -e "$tmp/x.svol" ] && [ ! -e "$tmp/x.vdb" ] || fail "a refused run wrote an output"
# A tool that touches no .vdb needs no module.
SVO_VDB_MODULE=$nomod "$bin/svo-gen" --res 8 -q -o "$tmp/nomod.svol" &&
    SVO_VDB_MODULE=$nomod "$bin/svo-pack" -q "$tmp/nomod.svol" -o "$tmp/nomod.svo" ||
    fail "svo-gen and svo-pack of .svol files needed the OpenVDB module"

# --- densities for other tools: --normalize, --export-scale, checked by vdb_print ----------
# vdb_value FILE Min|Max: the value range vdb_print -l reports for the first grid.
vdb_value() { vdb_print -l "$1" | sed -n "s/.*$2 value: *//p" | head -n 1; }
"$bin/svo-gen" --res 24 --seed 4 --threshold 120 -q -o "$tmp/raw.vdb" || fail "noise to raw.vdb failed"
"$bin/svo-gen" --res 24 --seed 4 --threshold 120 --normalize --json -o "$tmp/norm.vdb" \
    >"$tmp/norm.json" || fail "--normalize failed"
checks=$((checks + 1))
raw_max=$(vdb_value "$tmp/raw.vdb" Max) raw_min=$(vdb_value "$tmp/raw.vdb" Min)
norm_max=$(vdb_value "$tmp/norm.vdb" Max) norm_min=$(vdb_value "$tmp/norm.vdb" Min)
[ "$norm_max" = 1 ] || fail "--normalize: vdb_print's max is '$norm_max', wanted 1 (raw max $raw_max)"
# vdb_print prints 6 digits: the minimum must be raw_min / raw_max to that precision.
awk -v a="$norm_min" -v lo="$raw_min" -v hi="$raw_max" \
    'BEGIN { r = lo / hi; exit !(a > r * (1 - 1e-5) && a < r * (1 + 1e-5)) }' ||
    fail "--normalize: min $norm_min, wanted $raw_min / $raw_max"
[ "$(vdb_voxels "$tmp/norm.vdb")" = "$(vdb_voxels "$tmp/raw.vdb")" ] ||
    fail "--normalize changed the active voxels"
vdb_print -m "$tmp/norm.vdb" | grep -q "svo_density_scale: " || fail "norm.vdb lacks svo_density_scale"
jqe "$tmp/norm.json" ".max == 1 and (.density_scale * $raw_max - 1 | fabs) < 1e-5"
# --export-scale on an import: every value times S (max and min by vdb_print).
"$bin/svo-gen" --import "$tmp/raw.vdb" --export-scale 0.25 -q -o "$tmp/quarter.vdb" ||
    fail "--export-scale 0.25 failed"
checks=$((checks + 1))
q_max=$(vdb_value "$tmp/quarter.vdb" Max)
awk -v a="$q_max" -v b="$raw_max" 'BEGIN { exit !(a > b / 4 * (1 - 1e-5) && a < b / 4 * (1 + 1e-5)) }' ||
    fail "--export-scale 0.25: max $q_max, wanted $raw_max / 4"
# .svol outputs are scaled too (no metadata); svo-info reads the values back.
"$bin/svo-gen" --import "$tmp/norm.vdb" --export-scale 2 --json -q -o "$tmp/double.svol" \
    >"$tmp/double.json" || fail "--export-scale 2 to .svol failed"
"$bin/svo-info" --json "$tmp/double.svol" >"$tmp/double-info.json" || fail "svo-info double.svol failed"
jqe "$tmp/double-info.json" '.files[0].max == 2'
expect 2 "--normalize and --export-scale" svo-gen --res 8 --normalize --export-scale 2 -o "$tmp/x.vdb"
# Densities float cannot hold after scaling: refused, not turned into Inf or dropped voxels.
expect 2 "--export-scale: scale 1e+30: the largest density" \
    svo-gen --res 8 --low 1e9 --high 1e10 --threshold 0 --export-scale 1e30 -o "$tmp/x.vdb"
expect 2 "--export-scale: scale 1e-30: the smallest density" \
    svo-gen --res 8 --low 1e-20 --high 1e-19 --threshold 0 --export-scale 1e-30 -o "$tmp/x.vdb"
expect 2 "--export-scale: '0' is out of range\|--export-scale: 0 is out of range" \
    svo-gen --res 8 --export-scale 0 -o "$tmp/x.vdb"
[ ! -e "$tmp/x.vdb" ] || fail "a refused scale wrote x.vdb"

# --- noise straight to .vdb, read back by OpenVDB's vdb_print ------------------------------
checks=$((checks + 1))
"$bin/svo-gen" --dims 40,24,17 --seed 4 --threshold 120 --voxel-size 0.25,0.5,2 -q \
    -o "$tmp/n.svol" || fail "noise .svol failed"
"$bin/svo-gen" --dims 40,24,17 --seed 4 --threshold 120 --voxel-size 0.25,0.5,2 -q \
    -o "$tmp/n.vdb" || fail "noise .vdb failed"
"$bin/svo-info" --json "$tmp/n.svol" >"$tmp/n.json" || fail "svo-info n.svol failed"
want=$(json_field "$tmp/n.json" active_voxels)
got=$(vdb_voxels "$tmp/n.vdb")
checks=$((checks + 1))
[ -n "$want" ] && [ "$want" -gt 0 ] && [ "$got" = "$want" ] ||
    fail "n.vdb: vdb_print counts '$got' active voxels, the .svol holds '$want'"
vdb_print -l "$tmp/n.vdb" >"$tmp/n.print"
for f in "Name: density" "class: fog volume" "Background value: 0" \
    "voxel dimensions: \[0.25, 0.5, 2\]" "Tree_float_5_4_3"; do
    checks=$((checks + 1))
    grep -q -e "$f" "$tmp/n.print" || fail "vdb_print of n.vdb lacks '$f'"
done

# .vdb back to .svol: the same voxels, so svo-pack makes the same bytes from either.
checks=$((checks + 1))
"$bin/svo-gen" --import "$tmp/n.vdb" -q -o "$tmp/n2.svol" || fail "import of n.vdb failed"
"$bin/svo-pack" -q "$tmp/n.svol" -o "$tmp/n.svo" && "$bin/svo-pack" -q "$tmp/n2.svol" -o "$tmp/n2.svo" ||
    fail "packing failed"
cmp -s "$tmp/n.svo" "$tmp/n2.svo" || fail ".svol -> .vdb -> .svol changed the packed octree"
# svo-pack reads the .vdb directly, through the same import.
checks=$((checks + 1))
"$bin/svo-pack" -q "$tmp/n.vdb" -o "$tmp/n3.svo" || fail "svo-pack n.vdb failed"
cmp -s "$tmp/n.svo" "$tmp/n3.svo" || fail "svo-pack of the .vdb differs from that of the .svol"

# A packed .svo back to .vdb: what a lossless pack kept is every voxel.
checks=$((checks + 1))
"$bin/svo-gen" --import "$tmp/n.svo" -q -o "$tmp/k.vdb" || fail "import of n.svo failed"
got=$(vdb_voxels "$tmp/k.vdb")
[ "$got" = "$want" ] || fail "k.vdb (from the lossless .svo): $got active voxels, wanted $want"
# A lossy pack keeps fewer distinct leaves but covers the same space: merged leaves cover
# their empty siblings only when those are all equal, so the count cannot drop to 0.
checks=$((checks + 1))
"$bin/svo-pack" -q --max-depth 3 "$tmp/n.svol" -o "$tmp/c.svo" &&
    "$bin/svo-gen" --import "$tmp/c.svo" -q -o "$tmp/c.vdb" || fail "coarse .svo -> .vdb failed"
got=$(vdb_voxels "$tmp/c.vdb")
[ -n "$got" ] && [ "$got" -ge "$want" ] || fail "c.vdb (max-depth 3): $got active voxels, wanted >= $want"

# A failed import leaves an existing output as it was.
checks=$((checks + 1))
cp "$tmp/n2.svol" "$tmp/keep.svol"
"$bin/svo-gen" --import "$tmp/junk.vdb" -q -o "$tmp/n2.svol" 2>/dev/null && fail "junk import succeeded"
cmp -s "$tmp/n2.svol" "$tmp/keep.svol" || fail "a failed import changed the existing output"

# Who wrote it: svo-gen and the project's version, with OpenVDB's.
version=$(sed -n 's/^project(svo VERSION \([0-9.]*\).*/\1/p' "$src/CMakeLists.txt")
checks=$((checks + 1))
vdb_print -m "$tmp/n.vdb" | grep -q "^creator: svo-gen $version (OpenVDB [0-9][0-9.]*)$" ||
    fail "n.vdb's creator: $(vdb_print -m "$tmp/n.vdb" | grep creator)"
# Extensions in any case: -o N.VDB is a .vdb, IN.VDB an input (by content anyway).
checks=$((checks + 1))
"$bin/svo-gen" --import "$tmp/n.svol" -q -o "$tmp/N.VDB" && vdb_print "$tmp/N.VDB" >/dev/null &&
    "$bin/svo-pack" -q "$tmp/N.VDB" -o "$tmp/N.SVO" && [ -s "$tmp/N.SVO" ] || fail "upper-case .VDB/.SVO"
# A grid the file lacks is the file's content, like a grid of the wrong kind: exit 1, with
# the grids there are (svo-gen and svo-pack alike).
expect 1 "svo-gen: $tmp/n.vdb: no grid named 'densty'; grids: 'density' (float)" \
    svo-gen --import "$tmp/n.vdb" --grid densty -o "$tmp/x.svol"
expect 1 "svo-pack: $tmp/n.vdb: no grid named 'densty'; grids: 'density' (float)" \
    svo-pack "$tmp/n.vdb" --grid densty -o "$tmp/x.svo"
# Options on an input they do not apply to stay usage errors.
expect 2 ".vdb inputs only" svo-pack "$tmp/n.svol" --grid density -o "$tmp/x.svo"
# A level set: the message names the option, not the API's field.
if command -v vdb_tool >/dev/null 2>&1 && vdb_tool -sphere d=16 r=1 -write "$tmp/ls.vdb" >/dev/null 2>&1; then
    expect 1 "grid 'sphere' is a level set (signed distances, not densities); convert it with --level-set-to-fog" \
        svo-gen --import "$tmp/ls.vdb" -o "$tmp/x.svol"
    checks=$((checks + 1))
    grep -q "level_set_to_fog" "$tmp/err" && fail "the level-set message names the API field: $(cat "$tmp/err")"
    checks=$((checks + 1))
    "$bin/svo-gen" --import "$tmp/ls.vdb" --level-set-to-fog -q -o "$tmp/ls.svol" || fail "--level-set-to-fog failed"
fi

# Corrections, counted in the --json reports: a fog grid with negative densities, the
# per-voxel min of a noise grid (all voxels 1..2) and a level-set sphere (negative inside),
# made by vdb_tool (it keeps the first grid's name and class). svo-gen --import and
# svo-pack read it alike; the voxels stored plus the zeros and the clamped ones are the
# grid's active voxels as vdb_print counts them; svo-info counts what svo-gen stored.
if [ $have_jq -eq 1 ] && command -v vdb_tool >/dev/null 2>&1; then
    checks=$((checks + 1))
    "$bin/svo-gen" --dims 12,12,12 --threshold 0 --low 1 --high 2 -q -o "$tmp/pos.vdb" &&
        vdb_tool -quiet -sphere voxel=1 radius=4 center="(6,6,6)" width=2 -read "$tmp/pos.vdb" \
            -min -write "$tmp/neg.vdb" >/dev/null 2>&1 || fail "vdb_tool could not make neg.vdb"
    n=$(vdb_voxels "$tmp/neg.vdb")
    checks=$((checks + 1))
    "$bin/svo-gen" --import "$tmp/neg.vdb" --json -o "$tmp/neg.svol" >"$tmp/neg.gen.json" 2>"$tmp/err" &&
        "$bin/svo-pack" "$tmp/neg.vdb" --json -o "$tmp/neg.svo" >"$tmp/neg.pack.json" 2>>"$tmp/err" &&
        "$bin/svo-info" --json "$tmp/neg.svol" >"$tmp/neg.info.json" 2>>"$tmp/err" || fail "neg.vdb: $(cat "$tmp/err")"
    for r in gen pack; do
        jqe "$tmp/neg.$r.json" '.input_format == "vdb" and .grid.grid_class == "fog volume" and .grid.value_type == "float"'
        jqe "$tmp/neg.$r.json" '.corrections.clamped_negative > 0 and .corrections.fixed_nonfinite == 0'
        jqe "$tmp/neg.$r.json" '.grid.active_voxels == $n and .active_voxels + .grid.zero_voxels + .corrections.clamped_negative == $n' \
            --argjson n "$n"
    done
    jqe "$tmp/neg.pack.json" '.grid == $g[0].grid and .corrections == $g[0].corrections and .active_voxels == $g[0].active_voxels' \
        --slurpfile g "$tmp/neg.gen.json"
    jqe "$tmp/neg.info.json" '.files[0].active_voxels == $g[0].active_voxels and .files[0].dims == $g[0].dims' \
        --slurpfile g "$tmp/neg.gen.json"
fi

# --- real files from other tools -------------------------------------------------------------
real="$src/../shared/testdata/vdb"
if [ -d "$real" ]; then
    f="$real/smoke_000002.vdb"
    if [ -f "$f" ]; then
        checks=$((checks + 1))
        "$bin/svo-gen" --import "$f" --json -o "$tmp/s.svol" >"$tmp/s.json" || fail "import $f failed"
        want=$(vdb_voxels "$f")
        got=$(json_field "$tmp/s.json" active_voxels)
        [ "$got" = "$want" ] || fail "smoke_000002: $got voxels imported, vdb_print counts $want"
        jqe "$tmp/s.json" '.grid.active_voxels == $n and .active_voxels == $n and .corrections == {"clamped_negative": 0, "fixed_nonfinite": 0}' --argjson n "$want"
        jqe "$tmp/s.json" '.index_min == [1, 1, 11] and .grid.bbox_min == [1, 1, 11] and .grid.bbox_max == [51, 49, 90]'
        checks=$((checks + 1))
        "$bin/svo-gen" --import "$tmp/s.svol" -q -o "$tmp/s.vdb" || fail "export of s.svol failed"
        vdb_print -l "$f" | sed -n '/index to world/,/\]  *$/p' >"$tmp/t1"
        vdb_print -l "$tmp/s.vdb" | sed -n '/index to world/,/\]  *$/p' >"$tmp/t2"
        [ -s "$tmp/t1" ] && cmp -s "$tmp/t1" "$tmp/t2" || fail "smoke_000002: the transform changed on the way through"
        checks=$((checks + 1))
        [ "$(vdb_voxels "$tmp/s.vdb")" = "$want" ] || fail "s.vdb: voxel count changed"
        expect 1 "vec3s" svo-gen --import "$real/smoke_000001.vdb" --grid velocity -o "$tmp/x.svol"
        expect 1 "no grid named 'densty'; grids: " svo-gen --import "$real/smoke_000001.vdb" --grid densty -o "$tmp/x.svol"
        expect 1 "no active voxels" svo-gen --import "$real/smoke_000001.vdb" -o "$tmp/x.svol"
    fi
    f="$real/grid0.vdb"
    if [ -f "$f" ]; then
        expect 1 "(use --fix-nonfinite to zero such voxels)" svo-gen --import "$f" -o "$tmp/x.svol"
        checks=$((checks + 1))
        grep -q "fix_nonfinite" "$tmp/err" && fail "the non-finite message names the API field: $(cat "$tmp/err")"
        checks=$((checks + 1))
        "$bin/svo-gen" --import "$f" --fix-nonfinite --json -o "$tmp/g.svol" >"$tmp/g.json" ||
            fail "grid0 --fix-nonfinite failed"
        # Its NaN zeroed and its negative densities clamped, counted: together with the
        # zeros they are what vdb_print counts beyond the voxels stored.
        jqe "$tmp/g.json" '.corrections.fixed_nonfinite == 1 and .corrections.clamped_negative > 0'
        jqe "$tmp/g.json" '.grid.active_voxels == $n and .active_voxels + .grid.zero_voxels + .corrections.clamped_negative + .corrections.fixed_nonfinite == $n' \
            --argjson n "$(vdb_voxels "$f")"
    fi
else
    echo "test_import_cli: $real absent: real-file checks skipped"
fi

echo "test_import_cli: $checks checks, $fails failed"
[ $fails -eq 0 ] && rm -rf "$tmp"
[ $fails -eq 0 ]
