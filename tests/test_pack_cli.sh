#!/bin/sh
# test_pack_cli.sh - svo-pack and svo-info on the command line: usage errors exit 2 with
# one line naming the option; bad files exit 1 with the file and the reason; a failing run
# never touches an existing output; reports carry the fields they promise.
bindir="${SVO_BINARY_DIR:?}/bin"
for t in svo-gen svo-pack svo-info; do
    [ -x "$bindir/$t" ] || { echo "test_pack_cli: skipped: $t not built"; exit 77; }
done
tmp=$(mktemp -d "${TMPDIR:-/tmp}/svo-pack-cli-XXXXXX") || exit 1
fails=0
checks=0
fail() { echo "test_pack_cli: FAIL: $*"; fails=$((fails + 1)); }

# expect RC WORD TOOL ARGS...: exit code RC, one line on stderr naming WORD.
expect() {
    want=$1 word=$2 tool=$3
    shift 3
    checks=$((checks + 1))
    "$bindir/$tool" "$@" >"$tmp/out" 2>"$tmp/err"
    rc=$?
    lines=$(wc -l <"$tmp/err")
    if [ $rc -ne "$want" ]; then
        fail "$tool $*: exit $rc, wanted $want ($(cat "$tmp/err"))"
    elif [ "$lines" -ne 1 ]; then
        fail "$tool $*: $lines lines on stderr: $(cat "$tmp/err")"
    elif ! grep -q -e "$word" "$tmp/err"; then
        fail "$tool $*: message does not name '$word': $(cat "$tmp/err")"
    fi
}

"$bindir/svo-gen" --res 24 -o "$tmp/a.svol" --quiet || fail "svo-gen failed"
in="$tmp/a.svol"
out="$tmp/a.svo"

expect 2 "--bogus" svo-pack --bogus "$in" -o "$out"
expect 2 "--tolerance" svo-pack "$in" -o "$out" --tolerance -1
expect 2 "--tolerance" svo-pack "$in" -o "$out" --tolerance nan
expect 2 "--threshold" svo-pack "$in" -o "$out" --threshold abc
expect 2 "--max-depth" svo-pack "$in" -o "$out" --max-depth 0
expect 2 "--max-depth" svo-pack "$in" -o "$out" --max-depth 7
expect 2 "-o" svo-pack "$in"
expect 2 ".svo" svo-pack "$in" -o "$tmp/a.txt"
expect 2 "input" svo-pack -o "$out"
expect 2 "overwrite" svo-pack "$in" -o "$in"
expect 2 "-o" svo-pack "$in" -o
expect 1 "missing.svol: No such file or directory" svo-pack "$tmp/missing.svol" -o "$out"
mkdir "$tmp/dir"
expect 1 "svo-pack: $tmp/dir: Is a directory" svo-pack "$tmp/dir" -o "$out"
printf 'not a volume at all' >"$tmp/junk.svol"
expect 1 "bad magic" svo-pack "$tmp/junk.svol" -o "$out"
expect 2 "--bogus" svo-info --bogus "$in"
# No FILE is a usage error (2), as svo-info --help says.
expect 2 "no FILE given" svo-info
checks=$((checks + 1))
"$bindir/svo-info" --help | grep -q "2 a usage error (a bad option, or no FILE)" ||
    fail "svo-info --help does not document exit 2 for no FILE"
expect 1 "junk.svol" svo-info "$tmp/junk.svol"
# Missing files and directories: the system's reason, not "unknown magic".
expect 1 "svo-info: $tmp/nosuch.svo: No such file or directory" svo-info "$tmp/nosuch.svo"
expect 1 "svo-info: $tmp/dir: Is a directory" svo-info "$tmp/dir"
checks=$((checks + 1))
"$bindir/svo-info" --json "$tmp/nosuch.svo" 2>/dev/null | grep -q '"error": ".*nosuch.svo: No such file or directory"' ||
    fail "svo-info --json: a missing file's error"
# NanoVDB files, known by their magic whatever their name: not read, and what to do.
printf 'NanoVDB0\0\0\0\0\0\0\0\0' >"$tmp/teapot.nvdb"
cp "$tmp/teapot.nvdb" "$tmp/teapot.dat"
expect 1 "svo-pack: $tmp/teapot.nvdb: a NanoVDB file, which these tools do not read; convert it to .vdb first (nanovdb_convert $tmp/teapot.nvdb $tmp/teapot.vdb, from OpenVDB's NanoVDB tools), then: svo-pack $tmp/teapot.vdb -o $out" \
    svo-pack "$tmp/teapot.nvdb" -o "$out"
expect 1 "teapot.dat: a NanoVDB file" svo-pack "$tmp/teapot.dat" -o "$out"
expect 1 "teapot.nvdb: a NanoVDB file" svo-info "$tmp/teapot.nvdb"
# Extensions in any case: an upper-case output and inputs named in upper case.
checks=$((checks + 1))
cp "$in" "$tmp/X.SVOL"
"$bindir/svo-pack" "$tmp/X.SVOL" -q -o "$tmp/PYRO.SVO" 2>"$tmp/err" && [ -s "$tmp/PYRO.SVO" ] ||
    fail "svo-pack X.SVOL -o PYRO.SVO: $(cat "$tmp/err")"
checks=$((checks + 1))
"$bindir/svo-info" "$tmp/X.SVOL" "$tmp/PYRO.SVO" >/dev/null 2>"$tmp/err" || fail "svo-info X.SVOL PYRO.SVO: $(cat "$tmp/err")"
# A name in upper case with bad content still reaches the reader its extension names.
cp "$tmp/junk.svol" "$tmp/JUNK.SVOL"
expect 1 "JUNK.SVOL: byte 0: not a .svol volume file (bad magic)" svo-info "$tmp/JUNK.SVOL"
expect 2 "must end in .svo" svo-pack "$in" -o "$tmp/PYRO.SVOL"
# An output that is not named for its format: - (stdout) is taken as it is.
checks=$((checks + 1))
"$bindir/svo-pack" "$in" -q -o - >"$tmp/stdout.svo" 2>"$tmp/err" && "$bindir/svo-info" "$tmp/stdout.svo" >/dev/null ||
    fail "svo-pack -o -: $(cat "$tmp/err")"
# Without -q the report goes to stderr, the file alone to stdout: the same bytes as a file.
checks=$((checks + 1))
"$bindir/svo-pack" "$in" -o - >"$tmp/stdout2.svo" 2>"$tmp/err2" && "$bindir/svo-pack" "$in" -q -o "$tmp/file.svo" &&
    cmp -s "$tmp/stdout2.svo" "$tmp/file.svo" && grep -q -- "-> -" "$tmp/err2" ||
    fail "svo-pack -o - with its report: stdout is not the file's bytes: $(cat "$tmp/err2")"
# --version: the project's version (and OpenVDB's when linked) on stdout, exit 0.
for t in svo-pack svo-info; do
    checks=$((checks + 1))
    "$bindir/$t" --version >"$tmp/out" 2>"$tmp/err" && head -n 1 "$tmp/out" | grep -q "^$t [0-9]*\.[0-9]*\.[0-9]*$" ||
        fail "$t --version: $(cat "$tmp/out" "$tmp/err")"
done
checks=$((checks + 1))
"$bindir/svo-pack" --help | grep -q "^Exit status: 0 ok, 1 a file or runtime error" || fail "svo-pack --help: no exit status"

# A failing run leaves an existing output byte for byte as it was, and no temp file.
printf 'precious' >"$out"
expect 1 "junk.svol" svo-pack "$tmp/junk.svol" -o "$out"
checks=$((checks + 1))
[ "$(cat "$out")" = precious ] || fail "a failed pack changed the existing output"
checks=$((checks + 1))
ls "$tmp" | grep -q '\.tmp\.' && fail "a temp file was left: $(ls "$tmp")"

# Good runs: the output validates; --json has the Table 3.1 fields; help exits 0.
checks=$((checks + 1))
"$bindir/svo-pack" "$in" -o "$out" --json >"$tmp/pack.json" 2>"$tmp/err" || fail "pack failed: $(cat "$tmp/err")"
checks=$((checks + 1))
"$bindir/svo-info" "$in" "$out" >"$tmp/info" 2>&1 || fail "svo-info rejects good files: $(cat "$tmp/info")"
checks=$((checks + 1))
"$bindir/svo-info" --json "$out" | grep -q '"valid": true' || fail "svo-info --json"
# One bad file among good ones: exit 1, the good ones still reported.
checks=$((checks + 1))
"$bindir/svo-info" "$out" "$tmp/junk.svol" >"$tmp/info" 2>"$tmp/err"
[ $? -eq 1 ] && grep -q "valid" "$tmp/info" || fail "svo-info with one bad file"
# The reports through an independent parser (jq, docs/json.md). svo-pack: the common keys,
# the Table 3.1 figures and how they add up, the file's size as stat(1) sees it, no keys of
# the old names. svo-info: one object per run whatever the files, an entry per file in
# order, a bad file's error among good ones.
if command -v jq >/dev/null 2>&1; then
    # jqe FILE TEST [jq options]: FILE satisfies the jq expression TEST.
    jqe() {
        _jf=$1 _jt=$2
        shift 2
        checks=$((checks + 1))
        jq -e "$@" "$_jt" "$_jf" >/dev/null 2>"$tmp/jq.err" || fail "$(basename "$_jf"): not $_jt: $(cat "$_jf" "$tmp/jq.err")"
    }
    version=$("$bindir/svo-pack" --version | sed -n '1s/^svo-pack //p')
    p="$tmp/pack.json"
    jqe "$p" '.tool == "svo-pack" and .version == $v and .schema == 1 and keys_unsorted[:3] == ["tool", "version", "schema"]' --arg v "$version"
    jqe "$p" '.input == $i and .output == $o' --arg i "$in" --arg o "$out"
    jqe "$p" '.input_format == "svol" and .corrections == {"clamped_negative": 0, "fixed_nonfinite": 0} and (has("grid") | not)'
    jqe "$p" '.dims == [24, 24, 24] and .depth == 5 and .resolution == 32 and .max_depth == 5 and .threshold == 0 and .tolerance == 0'
    jqe "$p" '.voxels == 13824 and .active_voxels + .empty_voxels == .voxels and .active_voxels > 0 and (.empty_fraction - .empty_voxels / .voxels | fabs) < 1e-8'
    jqe "$p" '.ints % 8 == 0 and .array_bytes == 4 * .ints and .parents + .leaves + .empties == .ints'
    jqe "$p" '(.leaves_at_level | length) == .depth and (.leaves_at_level | add) == .leaves'
    jqe "$p" '.file_bytes == $n' --argjson n "$(stat -c %s "$out")"
    jqe "$p" '.read_seconds >= 0 and .build_seconds >= 0 and .write_seconds >= 0 and .peak_rss_bytes > 1000000'
    jqe "$p" '[has("flatten_seconds", "active", "skipped", "bytes", "peak_rss", "import")] | any | not'
    # Packed to stdout: no file size to give.
    "$bindir/svo-pack" "$in" -o /dev/null --json >"$tmp/null.json" 2>"$tmp/err" || fail "pack to /dev/null: $(cat "$tmp/err")"
    jqe "$tmp/null.json" 'has("file_bytes") | not'
    "$bindir/svo-info" --json "$in" "$out" >"$tmp/info.json" 2>"$tmp/err" || fail "svo-info --json: $(cat "$tmp/err")"
    jqe "$tmp/info.json" '.tool == "svo-info" and .version == $v and .schema == 1 and keys_unsorted == ["tool", "version", "schema", "files"]' --arg v "$version"
    jqe "$tmp/info.json" '[.files[] | .file] == [$a, $b] and [.files[] | .format] == ["svol", "svo"] and all(.files[]; .valid)' --arg a "$in" --arg b "$out"
    jqe "$tmp/info.json" '.files[0] | .format_version == "1.0" and .header_bytes == 192 and .file_bytes == $n and .payload_bytes < .file_bytes' --argjson n "$(stat -c %s "$in")"
    jqe "$tmp/info.json" '.files[0] | .voxels == 13824 and .active_voxels + .empty_voxels == .voxels and .bricks >= 1 and .bricks <= 27'
    jqe "$tmp/info.json" '.files[1] | .array_bytes == 4 * .ints and .resolution == 32 and (.world_min | length) == 3'
    jqe "$tmp/info.json" '[.files[] | has("version", "type", "active", "header_size")] | any | not'
    "$bindir/svo-info" --json "$out" "$tmp/junk.svol" "$tmp/nosuch.svo" >"$tmp/bad.json" 2>/dev/null
    jqe "$tmp/bad.json" '[.files[] | .valid] == [true, false, false] and (.files[1].error | test("junk.svol: byte 0: .*bad magic")) and (.files[2].error | test("nosuch.svo: No such file or directory"))'
    jqe "$tmp/bad.json" '.files[1:] | all(keys == ["error", "file", "valid"])'
else
    echo "test_pack_cli: jq missing (tools/dev setup test installs it): the --json checks are skipped"
fi
for t in svo-pack svo-info; do
    checks=$((checks + 1))
    "$bindir/$t" --help >/dev/null 2>&1 || fail "$t --help"
done
# A corrupted packed file is refused by svo-info with a byte offset.
checks=$((checks + 1))
head -c 300 "$out" >"$tmp/cut.svo"
"$bindir/svo-info" "$tmp/cut.svo" 2>"$tmp/err" >/dev/null
[ $? -eq 1 ] && grep -q "cut.svo: byte" "$tmp/err" || fail "truncated .svo: $(cat "$tmp/err")"
# The lossy knobs shrink the array and stay valid.
checks=$((checks + 1))
"$bindir/svo-pack" "$in" -o "$tmp/lod.svo" --max-depth 3 --quiet && "$bindir/svo-info" "$tmp/lod.svo" >/dev/null ||
    fail "--max-depth 3 output invalid"
checks=$((checks + 1))
a=$(stat -c %s "$out") b=$(stat -c %s "$tmp/lod.svo")
[ "$b" -lt "$a" ] || fail "--max-depth 3 did not shrink the file ($b vs $a bytes)"

# svo-info takes the transform apart: svo-gen's diagonal A is a scaling without rotation.
checks=$((checks + 1))
"$bindir/svo-gen" --dims 20,12,8 --voxel-size 0.01,0.02,0.01 -q -o "$tmp/p.svol" &&
    "$bindir/svo-pack" "$tmp/p.svol" -o "$tmp/p.svo" --quiet || fail "placement fixtures"
for f in p.svol p.svo; do
    "$bindir/svo-info" "$tmp/$f" >"$tmp/info" 2>&1 || fail "svo-info $f: $(cat "$tmp/info")"
    for line in "  voxel size      0.01 x 0.02 x 0.01" "  rotation        none" \
        "  translation     0.005, 0.01, 0.005"; do
        checks=$((checks + 1))
        grep -qxF "$line" "$tmp/info" || fail "svo-info $f lacks '$line': $(cat "$tmp/info")"
    done
    checks=$((checks + 1))
    grep -q "linear part" "$tmp/info" && fail "svo-info $f: a diagonal A is a scaled rotation"
    "$bindir/svo-info" --json "$tmp/$f" >"$tmp/info.json"
    for key in '"voxel_size": \[0.01, 0.02, 0.01\]' '"rotation": {"axis": \[1, 0, 0\], "degrees": 0}' \
        '"translation": \[0.005' '"scaled_rotation": true' '"index_to_world": \['; do
        checks=$((checks + 1))
        grep -q "$key" "$tmp/info.json" || fail "svo-info --json $f lacks $key"
    done
    checks=$((checks + 1))
    grep -q '"linear_note"' "$tmp/info.json" && fail "svo-info --json $f: linear_note for a scaled rotation"
done
# Rotated, sheared and near-singular headers (bytes 40..135 of a .svol, CRC at 188).
if command -v python3 >/dev/null 2>&1; then
    # set_xform IN OUT 12 numbers: a copy of IN with that transform and its header CRC fixed.
    set_xform() {
        python3 - "$@" <<'EOF'
import struct, sys, zlib
src, dst, m = sys.argv[1], sys.argv[2], [float(x) for x in sys.argv[3:15]]
b = bytearray(open(src, 'rb').read())
b[40:136] = struct.pack('<12d', *m)
b[188:192] = struct.pack('<I', zlib.crc32(bytes(b[:188])) & 0xffffffff)
open(dst, 'wb').write(b)
EOF
    }
    set_xform "$tmp/p.svol" "$tmp/rot.svol" 0 -0.5 0 1000  0.5 0 0 -250  0 0 0.5 77
    "$bindir/svo-info" "$tmp/rot.svol" >"$tmp/info" 2>&1 || fail "svo-info rot.svol: $(cat "$tmp/info")"
    for line in "  voxel size      0.5 x 0.5 x 0.5" "  rotation        90 deg about (0, 0, 1)" \
        "  translation     1000, -250, 77"; do
        checks=$((checks + 1))
        grep -qxF "$line" "$tmp/info" || fail "svo-info rot.svol lacks '$line': $(cat "$tmp/info")"
    done
    set_xform "$tmp/p.svol" "$tmp/shear.svol" 1 0.2 0 0  0 1 0 0  0 0 1 0
    "$bindir/svo-info" "$tmp/shear.svol" >"$tmp/info" 2>&1 || fail "svo-info shear.svol: $(cat "$tmp/info")"
    for line in "  rotation        undefined (see linear part)" \
        "  linear part     not a scaled rotation: sheared (columns 0,1 at 78.7 deg)"; do
        checks=$((checks + 1))
        grep -qxF "$line" "$tmp/info" || fail "svo-info shear.svol lacks '$line': $(cat "$tmp/info")"
    done
    "$bindir/svo-info" --json "$tmp/shear.svol" >"$tmp/info.json"
    for key in '"rotation": null' '"scaled_rotation": false' '"linear_note": "sheared (columns 0,1 at 78.7 deg)"'; do
        checks=$((checks + 1))
        grep -qF "$key" "$tmp/info.json" || fail "svo-info --json shear.svol lacks $key"
    done
    set_xform "$tmp/p.svol" "$tmp/flat.svol" 0.01 0 0.01 0  0 0.01 0 0  0 0 1e-15 0
    expect 1 "flat.svol: byte 40: transform is singular (" svo-info "$tmp/flat.svol"
fi

# The reference pack (the bench's baseline): svo-pack's bytes, and the tools' manners.
if [ -x "$bindir/svo-pack-reference" ]; then
    for th in 0 260; do
        checks=$((checks + 1))
        "$bindir/svo-pack" "$in" -o "$tmp/t$th.svo" --threshold $th --quiet &&
            "$bindir/svo-pack-reference" "$in" -o "$tmp/r$th.svo" --threshold $th --quiet &&
            cmp -s "$tmp/t$th.svo" "$tmp/r$th.svo" || fail "svo-pack-reference --threshold $th: not svo-pack's bytes"
    done
    checks=$((checks + 1))
    "$bindir/svo-pack-reference" "$in" -o "$tmp/r.svo" --json | grep -q '"peak_rss_bytes"' ||
        fail "svo-pack-reference --json lacks peak_rss_bytes"
    expect 2 "--bogus" svo-pack-reference --bogus "$in" -o "$tmp/r.svo"
    expect 2 "--threshold" svo-pack-reference "$in" -o "$tmp/r.svo" --threshold nan
    expect 2 "overwrite" svo-pack-reference "$in" -o "$in"
    expect 2 ".svo" svo-pack-reference "$in" -o "$tmp/r.txt"
    printf 'precious' >"$tmp/r.svo"
    expect 1 "bad magic" svo-pack-reference "$tmp/junk.svol" -o "$tmp/r.svo"
    checks=$((checks + 1))
    [ "$(cat "$tmp/r.svo")" = precious ] || fail "a failed reference pack changed the existing output"
fi

echo "test_pack_cli: $checks checks, $fails failed"
[ $fails -eq 0 ] && rm -rf "$tmp"
[ $fails -eq 0 ]
