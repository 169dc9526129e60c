#!/bin/sh
# test_safe_output.sh - output files are never destroyed, at the tool level:
#   SIGKILL mid-write  svo-gen and svo-pack killed (kill -9) while their temp file exists:
#                      the old output is intact byte for byte; what remains is one
#                      "OUT.tmp.XXXXXX" beside it (a killed process cannot clean up: the
#                      name says what it is, *.tmp.* is git-ignored), and a later run
#                      succeeds and leaves only its own output.
#   full disk          RLIMIT_FSIZE (ulimit -f, SIGXFSZ ignored so write() fails with EFBIG)
#                      under svo-gen (.svol, .vdb), svo-pack and svo-view's three outputs:
#                      exit 1 naming the file, old file intact, no temp file left.
#   output == input    refused with exit 2 before anything is read or written, also
#                      through a hard link and a symbolic link, for svo-gen --import,
#                      svo-pack and svo-view --screenshot/--optical-depth/--stats.
bindir="${SVO_BINARY_DIR:?}/bin"
for t in svo-gen svo-pack svo-info; do
    [ -x "$bindir/$t" ] || { echo "test_safe_output: skipped: $t not built"; exit 77; }
done
tmp=$(mktemp -d "${TMPDIR:-/tmp}/svo-safe-out-XXXXXX") || exit 1
fails=0
checks=0
fail() { echo "test_safe_output: FAIL: $*"; fails=$((fails + 1)); }
ok() { checks=$((checks + 1)); }
gen="$bindir/svo-gen" pack="$bindir/svo-pack" info="$bindir/svo-info" view="$bindir/svo-view"

# ---- SIGKILL mid-write -------------------------------------------------------------------
# kill_mid_write OUT CMD...: runs CMD, waits for OUT.tmp.* to appear and grow, kills -9.
# Returns 0 when the kill landed while the temp file existed.
kill_mid_write() {
    out=$1
    shift
    "$@" >/dev/null 2>&1 &
    pid=$!
    landed=1
    i=0
    while [ $i -lt 6000 ]; do # up to 60 s
        for f in "$out".tmp.*; do
            if [ -s "$f" ]; then
                kill -9 $pid 2>/dev/null && landed=0
                break 2
            fi
        done
        kill -0 $pid 2>/dev/null || break
        sleep 0.01
        i=$((i + 1))
    done
    kill -9 $pid 2>/dev/null
    wait $pid 2>/dev/null
    return $landed
}

"$gen" --res 24 -q -o "$tmp/old.svol" || fail "svo-gen --res 24"
"$pack" "$tmp/old.svol" -q -o "$tmp/old.svo" || fail "svo-pack old"
cp "$tmp/old.svol" "$tmp/keep.svol"
cp "$tmp/old.svo" "$tmp/keep.svo"
"$gen" --res 256 --threshold 0 --low 1 --high 400 -q -o "$tmp/big.svol" || fail "svo-gen big"

for what in gen pack; do
    if [ $what = gen ]; then
        out="$tmp/old.svol" keep="$tmp/keep.svol"
        set -- "$gen" --res 256 --threshold 0 --low 1 --high 400 --threads 1 -q -o "$out"
    else
        out="$tmp/old.svo" keep="$tmp/keep.svo"
        set -- "$pack" "$tmp/big.svol" -q -o "$out"
    fi
    ok
    if kill_mid_write "$out" "$@"; then
        cmp -s "$out" "$keep" || fail "$what: SIGKILL mid-write changed $out"
        left=$(ls "$out".tmp.* 2>/dev/null | wc -l)
        [ "$left" -le 1 ] || fail "$what: $left temp files after one kill"
        for f in "$out".tmp.*; do
            case "$f" in "$out".tmp.??????) ;; *) fail "$what: unexpected leftover name $f" ;; esac
        done
        "$info" "$out" >/dev/null || fail "$what: $out no longer valid after the kill"
        # A later run is unaffected: it succeeds, replaces the output, leaves no new temp.
        "$@" || fail "$what: the run after the kill failed"
        "$info" "$out" >/dev/null || fail "$what: the output of the run after the kill is invalid"
        after=$(ls "$out".tmp.* 2>/dev/null | wc -l)
        [ "$after" -eq "$left" ] || fail "$what: the run after the kill left $((after - left)) temp files"
        rm -f "$out".tmp.*
        cp "$keep" "$out"
    else
        fail "$what: never saw $out.tmp.* while it ran (the kill did not land mid-write)"
    fi
done

# ---- full disk: RLIMIT_FSIZE ---------------------------------------------------------------
# full_disk LIMIT_KB OUT KEEP CMD...: CMD under a file size limit must exit 1 naming OUT,
# leave OUT equal to KEEP and no OUT.tmp.* behind.
full_disk() {
    kb=$1 out=$2 keep=$3
    shift 3
    ok
    # stderr goes through a pipe: the file size limit would stop a message to a file too.
    ( (trap '' XFSZ; ulimit -f $((kb * 2)); exec "$@") 2>&1 >/dev/null; echo $? >"$tmp/rc") | cat >"$tmp/err"
    rc=$(cat "$tmp/rc")
    [ $rc -eq 1 ] || fail "full disk: $*: exit $rc, wanted 1: $(cat "$tmp/err")"
    grep -q -F "$out" "$tmp/err" || fail "full disk: $*: message does not name $out: $(cat "$tmp/err")"
    [ "$(wc -l <"$tmp/err")" -le 2 ] || fail "full disk: $*: $(wc -l <"$tmp/err") lines: $(cat "$tmp/err")"
    if [ -n "$keep" ]; then
        cmp -s "$out" "$keep" || fail "full disk: $*: $out changed"
    else
        [ ! -e "$out" ] || fail "full disk: $*: a partial $out was left"
    fi
    [ -z "$(ls "$out".tmp.* 2>/dev/null)" ] || fail "full disk: $*: temp file left: $(ls "$out".tmp.*)"
}
# The old files are small (24^3); the new ones need far more than 16 KiB.
full_disk 16 "$tmp/old.svol" "$tmp/keep.svol" "$gen" --res 96 --threshold 0 --low 1 -q -o "$tmp/old.svol"
full_disk 16 "$tmp/new.svol" "" "$gen" --res 96 --threshold 0 --low 1 -q -o "$tmp/new.svol"
full_disk 16 "$tmp/old.svo" "$tmp/keep.svo" "$pack" "$tmp/big.svol" -q -o "$tmp/old.svo"
full_disk 16 "$tmp/new.svo" "" "$pack" "$tmp/big.svol" -q -o "$tmp/new.svo"
if "$gen" --res 8 -q -o "$tmp/probe.vdb" 2>/dev/null; then
    cp "$tmp/probe.vdb" "$tmp/keep.vdb"
    full_disk 16 "$tmp/probe.vdb" "$tmp/keep.vdb" "$gen" --res 96 --threshold 0 --low 1 -q -o "$tmp/probe.vdb"
fi
if [ -x "$view" ]; then
    printf 'old' >"$tmp/keep.txt"
    # (The stats JSON is under 4 KiB: no room at all for it.)
    for o in --screenshot:png:4 --optical-depth:pfm:4 --stats:json:0; do
        opt=${o%%:*} rest=${o#*:}
        ext=${rest%%:*} kb=${rest#*:}
        cp "$tmp/keep.txt" "$tmp/old.$ext"
        full_disk "$kb" "$tmp/old.$ext" "$tmp/keep.txt" "$view" --headless --cpu --size 320x240 "$opt" "$tmp/old.$ext" "$tmp/keep.svo"
    done
fi

# ---- output == input -------------------------------------------------------------------------
# same_path WORD CMD...: exit 2, one line naming the option or file; the files untouched.
same_path() {
    word=$1
    shift
    ok
    "$@" >/dev/null 2>"$tmp/err"
    rc=$?
    [ $rc -eq 2 ] || fail "output == input: $*: exit $rc, wanted 2: $(cat "$tmp/err")"
    [ "$(wc -l <"$tmp/err")" -eq 1 ] || fail "output == input: $*: $(cat "$tmp/err")"
    grep -q -F -e "$word" "$tmp/err" || fail "output == input: $*: does not name $word: $(cat "$tmp/err")"
    cmp -s "$tmp/old.svol" "$tmp/keep.svol" || fail "output == input: $*: old.svol changed"
    cmp -s "$tmp/old.svo" "$tmp/keep.svo" || fail "output == input: $*: old.svo changed"
}
ln -f "$tmp/old.svo" "$tmp/hard.svo"
ln -sf "$tmp/old.svo" "$tmp/soft.svo"
ln -sf "$tmp/old.svol" "$tmp/soft.svol"
same_path "$tmp/old.svo" "$pack" "$tmp/old.svo" -q -o "$tmp/old.svo"
same_path "$tmp/hard.svo" "$pack" "$tmp/old.svo" -q -o "$tmp/hard.svo"
same_path "$tmp/soft.svo" "$pack" "$tmp/old.svo" -q -o "$tmp/soft.svo"
same_path "$tmp/old.svol" "$pack" "$tmp/old.svol" -q -o "$tmp/old.svol"
same_path "$tmp/old.svol" "$gen" --import "$tmp/old.svol" -q -o "$tmp/old.svol"
same_path "$tmp/soft.svol" "$gen" --import "$tmp/old.svol" -q -o "$tmp/soft.svol"
if [ -x "$view" ]; then
    for opt in --screenshot --optical-depth --stats; do
        same_path "$opt" "$view" --headless --cpu --size 8x8 "$opt" "$tmp/old.svo" "$tmp/old.svo"
        same_path "$opt" "$view" --headless --cpu --size 8x8 "$opt" "$tmp/hard.svo" "$tmp/old.svo"
    done
    same_path "--optical-depth" "$view" --headless --cpu --size 8x8 --screenshot "$tmp/x.png" \
        --optical-depth "$tmp/x.png" "$tmp/old.svo"
    same_path "--stats" "$view" --headless --cpu --size 8x8 --optical-depth "$tmp/x.pfm" \
        --stats "$tmp/x.pfm" "$tmp/old.svo"
fi

echo "test_safe_output: $checks checks, $fails failed"
if [ $fails -eq 0 ]; then rm -rf "$tmp"; exit 0; fi
exit 1
