#!/bin/sh
# test_gen_cli.sh - svo-gen's command line: usage errors exit 2 with one line naming the
# option, --help exits 0, a good run writes a readable .svol, --json prints the fields.
bin="${SVO_BINARY_DIR:?}/bin/svo-gen"
[ -x "$bin" ] || { echo "test_gen_cli: skipped: $bin not built"; exit 77; }
tmp=$(mktemp -d "${TMPDIR:-/tmp}/svo-gen-cli-XXXXXX") || exit 1
fails=0
checks=0

fail() { echo "test_gen_cli: FAIL: $*"; fails=$((fails + 1)); }

# expect_usage "WORD" ARGS...: exit 2, exactly one line on stderr, naming WORD.
expect_usage() {
    word=$1
    shift
    checks=$((checks + 1))
    "$bin" "$@" >"$tmp/out" 2>"$tmp/err"
    rc=$?
    lines=$(wc -l <"$tmp/err")
    if [ $rc -ne 2 ]; then
        fail "'$*' exited $rc, wanted 2"
    elif [ "$lines" -ne 1 ]; then
        fail "'$*' printed $lines lines on stderr: $(cat "$tmp/err")"
    elif ! grep -q -e "$word" "$tmp/err"; then
        fail "'$*': message does not name $word: $(cat "$tmp/err")"
    fi
}

out="$tmp/a.svol"
expect_usage "--bogus" --bogus --res 8 -o "$out"
expect_usage "--res" -o "$out" --res
expect_usage "--res" --res abc -o "$out"
# The ranges quoted are the real ones (the formats' axis limit), not the parser's.
expect_usage "--res: 0 is out of range (allowed: 1..65536)" --res 0 -o "$out"
expect_usage "--res: -3 is out of range (allowed: 1..65536)" --res -3 -o "$out"
expect_usage "--dims: 0 is out of range (allowed: 1..65536)" --dims 8,0,8 -o "$out"
expect_usage "--res: 65537 x 65537 x 65537: at most 65536 voxels are allowed along an axis" --res 65537 -o "$out"
expect_usage "--persistence: 0 is out of range (allowed: 1e-06..1e+06)" --res 8 --persistence 0 -o "$out"
# Past the formats' axis limit: refused up front with the memory such a grid could need.
expect_usage "bytes" --res 100000 -o "$out"
expect_usage "--dims" --dims 8,8,70000 -o "$out"
expect_usage "--res" --res 99999999999 -o "$out"
expect_usage "--octaves" --res 8 --octaves -1 -o "$out"
expect_usage "--threshold" --res 8 --threshold nan -o "$out"
expect_usage "--threshold" --res 8 --threshold -1 -o "$out"
expect_usage "--dims" --dims 1,2 -o "$out"
expect_usage "--dims" --dims 4,4,0 -o "$out"
expect_usage "--seed" --res 8 --seed x -o "$out"
expect_usage "--threads" --res 8 --threads 0 -o "$out"
expect_usage "--voxel-size" --res 8 --voxel-size 0 -o "$out"
expect_usage "--offset" --res 8 --offset 1,2 -o "$out"
expect_usage "--low" --res 8 --low 5 --high 5 -o "$out"
# Both 0 is no range, not the library's "defaults".
expect_usage "--low 0 must be below --high 0" --res 8 --low 0 --high 0 -o "$out"
expect_usage "lattice" --res 8 --octaves 32 --scale 1 -o "$out"
expect_usage "-o" --res 8
expect_usage ".svol" --res 8 -o "$tmp/a.png"
expect_usage "--res" --res 8 --dims 8,8,8 -o "$out"
expect_usage "unexpected" --res 8 -o "$out" extra

checks=$((checks + 1))
"$bin" --help >"$tmp/help" 2>&1 || fail "--help exited $?"
grep -q -e "--threshold" "$tmp/help" || fail "--help does not list --threshold"
for f in "--res N              N x N x N voxels, 1..65536" "--persistence P      amplitude ratio between octaves, 1e-6..1e6" \
    "^Exit status: 0 ok, 1 a file or runtime error" "--version"; do
    checks=$((checks + 1))
    grep -q -e "$f" "$tmp/help" || fail "--help lacks '$f'"
done
checks=$((checks + 1))
"$bin" --version >"$tmp/v" 2>"$tmp/err" && head -n 1 "$tmp/v" | grep -q '^svo-gen [0-9]*\.[0-9]*\.[0-9]*$' ||
    fail "--version: $(cat "$tmp/v" "$tmp/err")"

# Extensions in any case.
checks=$((checks + 1))
"$bin" --res 8 -q -o "$tmp/UP.SVOL" 2>"$tmp/err" && [ -s "$tmp/UP.SVOL" ] || fail "-o UP.SVOL: $(cat "$tmp/err")"
checks=$((checks + 1))
"$bin" --import "$tmp/UP.SVOL" -q -o "$tmp/Again.Svol" 2>"$tmp/err" && [ -s "$tmp/Again.Svol" ] ||
    fail "--import UP.SVOL -o Again.Svol: $(cat "$tmp/err")"
# Input files: the system's reason when missing or a directory (exit 1).
checks=$((checks + 1))
"$bin" --import "$tmp/nosuch.svol" -o "$tmp/x.svol" >/dev/null 2>"$tmp/err"
rc=$?
[ $rc -eq 1 ] && grep -q "^svo-gen: $tmp/nosuch.svol: No such file or directory$" "$tmp/err" ||
    fail "--import of a missing file: exit $rc: $(cat "$tmp/err")"
checks=$((checks + 1))
"$bin" --import "$tmp" -o "$tmp/x.svol" >/dev/null 2>"$tmp/err"
rc=$?
[ $rc -eq 1 ] && grep -q "^svo-gen: $tmp: Is a directory$" "$tmp/err" ||
    fail "--import of a directory: exit $rc: $(cat "$tmp/err")"

# A good run, then the file through svo_volume_read (via the test helper when built).
checks=$((checks + 1))
if ! "$bin" --dims 37,20,9 --threshold 0 --seed 3 --voxel-size 0.5 -o "$out" --json \
    >"$tmp/json" 2>"$tmp/err"; then
    fail "good run failed: $(cat "$tmp/err")"
fi
[ -s "$out" ] || fail "no output file"
checks=$((checks + 1))
[ "$(wc -l <"$tmp/json")" -eq 1 ] && grep -q '^{.*}$' "$tmp/json" || fail "--json is not one line"
# The report through an independent parser (jq, docs/json.md): the common keys, the figures
# this volume must have (37 x 20 x 9 voxels, all above threshold 0), no keys of the old names.
if command -v jq >/dev/null 2>&1; then
    version=$("$bin" --version | sed -n '1s/^svo-gen //p')
    for t in '.tool == "svo-gen" and .version == $v and .schema == 1 and (keys_unsorted[:3] == ["tool", "version", "schema"])' \
        '.output == $o and (has("input") | not)' \
        '.dims == [37, 20, 9] and .index_min == [0, 0, 0] and (.index_to_world | length) == 12' \
        '.voxel_size == [0.5, 0.5, 0.5] and .index_to_world[0] == 0.5 and .index_to_world[5] == 0.5' \
        '.voxels == 6660 and .active_voxels == 6660 and .empty_voxels == 0 and .empty_fraction == 0' \
        '.min > 0 and .max >= .min and .mean >= .min and .mean <= .max and .threshold == 0' \
        '.seed == 3 and .threads >= 1 and .bricks <= .bricks_total and .evaluations > 0' \
        '.gen_seconds >= 0 and .write_seconds >= 0 and .peak_rss_bytes > 1000000' \
        '[has("peak_rss", "active", "skipped", "flatten_seconds", "import")] | any | not'; do
        checks=$((checks + 1))
        jq -e --arg v "$version" --arg o "$out" "$t" "$tmp/json" >/dev/null ||
            fail "--json: not $t: $(cat "$tmp/json")"
    done
else
    echo "test_gen_cli: jq missing (tools/dev setup test installs it): the --json checks are skipped"
fi
reader="${SVO_BINARY_DIR}/bin/test_gen"
if [ -x "$reader" ]; then
    checks=$((checks + 1))
    "$reader" --read "$out" 37 20 9 6660 >"$tmp/read" 2>&1 || fail "svo_volume_read: $(cat "$tmp/read")"
fi

# Quiet text run: nothing on stdout; default run prints a report.
checks=$((checks + 1))
"$bin" --res 16 -q -o "$tmp/b.svol" >"$tmp/q" 2>&1 || fail "quiet run failed"
[ -s "$tmp/q" ] && fail "--quiet printed: $(cat "$tmp/q")"
checks=$((checks + 1))
"$bin" --res 16 -o "$tmp/b.svol" >"$tmp/t" 2>&1 || fail "text run failed"
grep -q "active" "$tmp/t" || fail "text report lacks 'active'"

# Runtime error: unwritable output -> exit 1, one line naming the file.
checks=$((checks + 1))
"$bin" --res 8 -o "$tmp/no/such/dir/c.svol" >/dev/null 2>"$tmp/err"
rc=$?
[ $rc -eq 1 ] || fail "unwritable output exited $rc, wanted 1"
grep -q "c.svol" "$tmp/err" || fail "runtime error does not name the file: $(cat "$tmp/err")"

# -o - writes a .svol to stdout, the report to stderr: the same bytes as a file.
checks=$((checks + 1))
"$bin" --res 24 --seed 4 --threshold 120 -o - >"$tmp/stdout.svol" 2>"$tmp/err" &&
    "$bin" --res 24 --seed 4 --threshold 120 -q -o "$tmp/file.svol" &&
    cmp -s "$tmp/stdout.svol" "$tmp/file.svol" && grep -q "^-: 24x24x24" "$tmp/err" ||
    fail "svo-gen -o -: stdout is not the file's bytes: $(cat "$tmp/err")"
expect_usage "--json: not allowed with -o -" --res 8 --json -o -

echo "test_gen_cli: $checks checks, $fails failed"
[ $fails -eq 0 ] && rm -rf "$tmp"
[ $fails -eq 0 ]
