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
expect 1 "missing.svol" svo-pack "$tmp/missing.svol" -o "$out"
printf 'not a volume at all' >"$tmp/junk.svol"
expect 1 "bad magic" svo-pack "$tmp/junk.svol" -o "$out"
expect 2 "--bogus" svo-info --bogus "$in"
expect 2 "no file" svo-info
expect 1 "junk.svol" svo-info "$tmp/junk.svol"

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
for f in build_seconds flatten_seconds ints bytes skipped parents leaves empties peak_rss_bytes leaves_at_level; do
    checks=$((checks + 1))
    grep -q "\"$f\"" "$tmp/pack.json" || fail "pack --json lacks $f"
done
checks=$((checks + 1))
"$bindir/svo-info" "$in" "$out" >"$tmp/info" 2>&1 || fail "svo-info rejects good files: $(cat "$tmp/info")"
checks=$((checks + 1))
"$bindir/svo-info" --json "$out" | grep -q '"valid": true' || fail "svo-info --json"
# One bad file among good ones: exit 1, the good ones still reported.
checks=$((checks + 1))
"$bindir/svo-info" "$out" "$tmp/junk.svol" >"$tmp/info" 2>"$tmp/err"
[ $? -eq 1 ] && grep -q "valid" "$tmp/info" || fail "svo-info with one bad file"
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
