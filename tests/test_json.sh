#!/bin/sh
# test_json.sh - the four tools' --json reports (docs/json.md) read with jq, a JSON parser
# that shares nothing with them: every object opens with tool, version and schema; a key
# means the same figure, with the same type, in every report, and the reports of one
# volume agree on its values; the values agree with what other programs say about the
# files (stat, the PNG's and PFM's own headers, OpenVDB's vdb_print) and with the options
# given. One volume is generated, packed, described and rendered.
bin="${SVO_BINARY_DIR:?}/bin"
me=test_json
for t in svo-gen svo-pack svo-info; do
    [ -x "$bin/$t" ] || { echo "$me: skipped: $bin/$t not built"; exit 77; }
done
command -v jq >/dev/null 2>&1 ||
    { echo "$me: skipped: jq not installed (tools/dev setup test installs it)"; exit 77; }
tmp=$(mktemp -d "${TMPDIR:-/tmp}/svo-json-XXXXXX") || exit 1
fails=0
checks=0
fail() { echo "$me: FAIL: $*"; fails=$((fails + 1)); }

# jqe FILE TEST [jq options]: FILE satisfies the jq expression TEST.
jqe() {
    _jf=$1 _jt=$2
    shift 2
    checks=$((checks + 1))
    jq -e "$@" "$_jt" "$_jf" >/dev/null 2>"$tmp/jq.err" ||
        fail "$(basename "$_jf"): not $_jt: $(head -c 3000 "$_jf") $(cat "$tmp/jq.err")"
}
# run CMD...: CMD must exit 0.
run() {
    checks=$((checks + 1))
    "$@" 2>"$tmp/err" || fail "$*: exit $?: $(cat "$tmp/err")"
}

view=""
[ -x "$bin/svo-view" ] && view="$bin/svo-view"
run "$bin/svo-gen" --dims 40,24,17 --seed 4 --threshold 120 --voxel-size 0.25,0.5,2 --json \
    -o "$tmp/a.svol" >"$tmp/gen.json"
run "$bin/svo-pack" "$tmp/a.svol" -o "$tmp/a.svo" --json >"$tmp/pack.json"
run "$bin/svo-info" --json "$tmp/a.svol" "$tmp/a.svo" >"$tmp/info.json"
jq '.files[0]' "$tmp/info.json" >"$tmp/info-svol.json"
jq '.files[1]' "$tmp/info.json" >"$tmp/info-svo.json"
reports="gen pack info"
if [ -n "$view" ]; then
    run "$view" --headless --cpu --size 33x21 --frames 2 --eye 10,8,12 --target 0,3,0 --fov 40 \
        --screenshot "$tmp/v.png" --optical-depth "$tmp/v.pfm" --stats "$tmp/v.json" --json \
        "$tmp/a.svo" >"$tmp/view.json"
    run "$view" --headless --cpu --size 16x12 --mode texture --step 0.2 --filter linear --up +z \
        --volume-size 4 --json "$tmp/a.svo" >"$tmp/view-texture.json"
    reports="$reports view view-texture"
else
    echo "$me: svo-view not built: its report is not checked"
fi

# --- the common keys, first, in every report -------------------------------------------------
for r in $reports; do
    case $r in view*) t=svo-view ;; *) t=svo-$r ;; esac
    v=$("$bin/$t" --version | sed -n "1s/^$t //p")
    jqe "$tmp/$r.json" 'keys_unsorted[:3] == ["tool", "version", "schema"] and .tool == $t and .version == $v and .schema == 1' \
        --arg t "$t" --arg v "$v"
done
[ "$(wc -l <"$tmp/gen.json")" -eq 1 ] && [ "$(wc -l <"$tmp/pack.json")" -eq 1 ] || fail "gen or pack: not one line"

# --- one vocabulary ---------------------------------------------------------------------------
# Keys are snake_case, none of the names the reports had before schema 1 is left, and a
# key holds the same JSON type wherever it occurs (a figure is never a number in one report
# and a string in another). The per-file objects of svo-info count as reports of their own.
all="$tmp/gen.json $tmp/pack.json $tmp/info-svol.json $tmp/info-svo.json"
[ -n "$view" ] && all="$all $tmp/view.json $tmp/view-texture.json"
# shellcheck disable=SC2086
jq -s '.' $all >"$tmp/all.json"
jqe "$tmp/all.json" '[.[] | paths | .[] | strings] | all(test("^[a-z][a-z0-9_]*$"))'
jqe "$tmp/all.json" '[.[] | paths | .[] | strings] - ["peak_rss", "active", "skipped", "flatten_seconds", "bytes", "type", "class", "header_size", "import"] == [.[] | paths | .[] | strings]'
jqe "$tmp/all.json" '([.[2], .[3]] | all(has("version") | not)) and ([.[0], .[1]] + .[4:] | all(has("version")))'
jqe "$tmp/all.json" '[.[] | paths(scalars) as $p | {key: ($p | map(strings) | last), type: (getpath($p) | type)}]
    | group_by(.key) | map(select((map(.type) | unique | length) > 1)) == []'
# Times end in _seconds (frames: frame_ms), sizes in _bytes: numbers >= 0, and every
# key that ends so is one.
jqe "$tmp/all.json" '[paths as $p | select($p[-1] | strings | test("_(seconds|bytes)$")) | getpath($p)]
    | length >= 16 and all(type == "number" and . >= 0)'
jqe "$tmp/all.json" '[.[0], .[1]] + .[4:] | all(.peak_rss_bytes > 0) and .[0].peak_rss_bytes > 1000000'

# --- the same volume, the same figures under the same names -----------------------------------
# svo-gen's figures against svo-info's reading of the .svol it wrote (another code path:
# the file read back, the statistics recomputed); the mean is summed in another order.
for k in dims index_min index_to_world voxels active_voxels empty_voxels empty_fraction bricks min max; do
    jqe "$tmp/gen.json" ".$k == \$i[0].$k" --slurpfile i "$tmp/info-svol.json"
done
jqe "$tmp/gen.json" '(.mean - $i[0].mean | fabs) <= 1e-12 * .mean' --slurpfile i "$tmp/info-svol.json"
jqe "$tmp/info-svol.json" '.voxel_size == [0.25, 0.5, 2] and .format == "svol" and .valid'
# svo-pack's figures against svo-info's reading of the .svo, and against svo-gen's.
for k in dims index_min index_to_world depth resolution ints array_bytes file_bytes parents leaves empties leaves_at_level value_scale; do
    jqe "$tmp/pack.json" ".$k == \$i[0].$k" --slurpfile i "$tmp/info-svo.json"
done
for k in dims index_min index_to_world voxels active_voxels empty_voxels empty_fraction; do
    jqe "$tmp/pack.json" ".$k == \$g[0].$k" --slurpfile g "$tmp/gen.json"
done
jqe "$tmp/pack.json" '.input == $g[0].output and .output == $i[0].file' --slurpfile g "$tmp/gen.json" \
    --slurpfile i "$tmp/info-svo.json"
# File sizes as stat(1) sees them.
jqe "$tmp/info-svol.json" '.file_bytes == $n' --argjson n "$(stat -c %s "$tmp/a.svol")"
jqe "$tmp/pack.json" '.file_bytes == $n' --argjson n "$(stat -c %s "$tmp/a.svo")"
# OpenVDB's count of the same volume written as a .vdb.
if command -v vdb_print >/dev/null 2>&1 &&
    "$bin/svo-gen" --dims 40,24,17 --seed 4 --threshold 120 --voxel-size 0.25,0.5,2 --json \
        -o "$tmp/a.vdb" >"$tmp/gen-vdb.json" 2>/dev/null; then
    n=$(vdb_print -l "$tmp/a.vdb" | sed -n 's/.*Number of active voxels: *//p' | tr -d ', ' | head -n 1)
    jqe "$tmp/gen.json" '.active_voxels == $n' --argjson n "${n:-0}"
    run "$bin/svo-info" --json "$tmp/a.vdb" >"$tmp/info-vdb.json"
    jqe "$tmp/info-vdb.json" '.files[0] | .format == "vdb" and .file_bytes == $s and (.grids | length) == 1 and
        .grids[0].name == "density" and .grids[0].value_type == "float" and .grids[0].grid_class == "fog volume" and
        .grids[0].active_voxels == $n and .grids[0].voxel_size == [0.25, 0.5, 2]' \
        --argjson n "${n:-0}" --argjson s "$(stat -c %s "$tmp/a.vdb")"
    # Imported back: the grid's figures under svo-info's names, nothing to correct.
    run "$bin/svo-pack" "$tmp/a.vdb" -o "$tmp/b.svo" --json >"$tmp/pack-vdb.json"
    jqe "$tmp/pack-vdb.json" '.input_format == "vdb" and .grid.name == $i[0].files[0].grids[0].name and
        .grid.active_voxels == $i[0].files[0].grids[0].active_voxels and .grid.value_type == "float" and
        .corrections == {"clamped_negative": 0, "fixed_nonfinite": 0} and .active_voxels == $g[0].active_voxels' \
        --slurpfile i "$tmp/info-vdb.json" --slurpfile g "$tmp/gen.json"
fi

# --- svo-view: what it rendered, against the options and the files it wrote --------------------
if [ -n "$view" ]; then
    checks=$((checks + 1))
    cmp -s "$tmp/view.json" "$tmp/v.json" || fail "--json and --stats FILE differ: $(diff "$tmp/view.json" "$tmp/v.json")"
    # The image size from the PNG's IHDR (bytes 16..23, big-endian) and the PFM's header.
    set -- $(od -An -tu1 -j16 -N8 "$tmp/v.png")
    pw=$(( ($1 << 24) + ($2 << 16) + ($3 << 8) + $4 )) ph=$(( ($5 << 24) + ($6 << 16) + ($7 << 8) + $8 ))
    set -- $(head -c 32 "$tmp/v.pfm" | sed -n 2p)
    jqe "$tmp/view.json" '.width == 33 and .height == 21 and .width == $pw and .height == $ph and .width == $fw and .height == $fh' \
        --argjson pw "$pw" --argjson ph "$ph" --argjson fw "${1:-0}" --argjson fh "${2:-0}"
    jqe "$tmp/view.json" '.input == $p[0].output and .dims == $p[0].dims and .depth == $p[0].depth' --slurpfile p "$tmp/pack.json"
    jqe "$tmp/view.json" '.outputs == {"screenshot": ($d + "/v.png"), "optical_depth": ($d + "/v.pfm"), "stats": ($d + "/v.json")}' --arg d "$tmp"
    jqe "$tmp/view.json" '.device == "cpu" and .mode == "octree" and .traversal == "lattice" and .composite == "beer" and
        .shadows and .ray_stop and (.volume_only | not) and (has("step") or has("filter") | not) and .sigma_scale > 0'
    jqe "$tmp/view.json" '.camera == {"eye": [10, 8, 12], "target": [0, 3, 0], "fov_degrees": 40} and (.light | length) == 3'
    jqe "$tmp/view.json" '.placement | .up == "+y" and (.world_units | not) and .volume_size == 8 and
        ([.box_max, .box_min] | transpose | map(.[0] - .[1]) | max) == 8'
    jqe "$tmp/view.json" '.frames == 2 and .warmup_frames == 1 and (.frame_ms.all | length) == 2 and
        .frame_ms.min <= .frame_ms.median and .frame_ms.median <= .frame_ms.max and .frame_ms.min >= 0'
    jqe "$tmp/view.json" '.nodes_visited.max >= .nodes_visited.mean and .nodes_visited.max > 0 and .samples_taken.max >= .samples_taken.mean'
    jqe "$tmp/view-texture.json" '.mode == "texture" and .step == 0.2 and .filter == "linear" and (.half | not) and
        (has("traversal") or has("nodes_visited") | not) and .samples_taken.max > 0 and .outputs == {} and .frames == 1'
    jqe "$tmp/view-texture.json" '.placement | .up == "+z" and .volume_size == 4 and
        ([.box_max, .box_min] | transpose | map(.[0] - .[1]) | max) == 4'
fi

echo "$me: $checks checks, $fails failed"
[ $fails -eq 0 ] && rm -rf "$tmp"
[ $fails -eq 0 ]
