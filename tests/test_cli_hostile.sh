#!/bin/sh
# test_cli_hostile.sh - every tool's command line against hostile values, table-driven:
# each numeric option gets malformed numbers, NaN, infinities, overflow, negative and
# absurd sizes, an empty value and no value at all; plus unknown options and --help on
# every tool. A refusal must exit 2 with exactly one line on stderr that names the option
# and says what is allowed ("allowed", "must", "only", "needs", "unknown", ...), and must
# leave no output file behind. Requests too large for memory are refused up front (within
# seconds, before allocating) with the bytes they would need.
bindir="${SVO_BINARY_DIR:?}/bin"
for t in svo-gen svo-pack svo-info; do
    [ -x "$bindir/$t" ] || { echo "test_cli_hostile: skipped: $t not built"; exit 77; }
done
tmp=$(mktemp -d "${TMPDIR:-/tmp}/svo-cli-hostile-XXXXXX") || exit 1
fails=0
checks=0
fail() { echo "test_cli_hostile: FAIL: $*"; fails=$((fails + 1)); }

# refuse WORD TOOL ARGS...: exit 2, one line on stderr naming WORD and what is allowed,
# and no file left in $tmp/out/. Shell builtins only (a few hundred runs): $runner may
# hold "timeout 60" for the runs that must end quickly.
runner=""
refuse() {
    word=$1 tool=$2
    shift 2
    checks=$((checks + 1))
    $runner "$bindir/$tool" "$@" >/dev/null 2>"$tmp/stderr"
    rc=$?
    lines=0 msg=""
    while IFS= read -r line || [ -n "$line" ]; do
        lines=$((lines + 1))
        msg="$msg$line"
    done <"$tmp/stderr"
    left=""
    for f in "$tmp/out"/* "$tmp/out"/.[!.]*; do [ -e "$f" ] && left="$left $f"; done
    if [ $rc -ne 2 ]; then
        fail "$tool $*: exit $rc, wanted 2 ($msg)"
    elif [ "$lines" -ne 1 ]; then
        fail "$tool $*: $lines lines on stderr: $msg"
    else
        case "$msg" in
        *"$word"*) ;;
        *) fail "$tool $*: message does not name '$word': $msg" ;;
        esac
        case "$msg" in
        *allowed* | *must* | *only* | *needs* | *unknown* | *required* | *"not of the form"* | \
            *give* | *would* | *overwrite* | *"at most"* | *"takes no value"*) ;;
        *) fail "$tool $*: message does not say what is allowed: $msg" ;;
        esac
    fi
    if [ -n "$left" ]; then
        fail "$tool $*: left files:$left"
        rm -rf "$tmp/out"
        mkdir "$tmp/out"
    fi
}
mkdir "$tmp/out"

# Bad values by kind; each value is tried as "--opt VALUE". svo-view (which starts in
# 10 ms) gets every value; svo-gen and svo-pack, which load OpenVDB's libraries at start
# (about 0.1 s a run), get one of each class (malformed, NaN, infinity, overflow) unless
# SVO_CLI_FULL=1. The same parser (tools/common/tool_util.c) serves every tool.
# shellcheck disable=SC2034 # used through eval in check_option
ints_all="abc nan 1.5 1e3 0x10 12abc 99999999999999999999 -99999999999999999999 ++1"
reals_all="abc nan NaN -nan inf -inf Infinity 1e999 -1e999 1,2 0x1p5000 4..2 1e"
triples_all="1,2 1,2,3,4 1,,3 ,1,2 a,b,c nan,1,1 1,inf,1 1e999,0,0 1;2;3"
ints_few="abc 1.5 99999999999999999999"
reals_few="abc nan -inf 1e999"
triples_few="1,2 1,2,3,4 nan,1,1 1e999,0,0"

# check_option TOOL KIND OPTION LO_BAD HI_BAD FIXED_ARGS...: the table row of one option.
# LO_BAD and HI_BAD are just outside the allowed range ("-" when there is no such side).
check_option() {
    tool=$1 kind=$2 opt=$3 lo=$4 hi=$5
    shift 5
    set_ok=few
    [ "$tool" = svo-view ] || [ "${SVO_CLI_FULL:-0}" = 1 ] && set_ok=all
    case $kind in
    int) eval "vals=\$ints_$set_ok" ;;
    real) eval "vals=\$reals_$set_ok" ;;
    triple) eval "vals=\$triples_$set_ok" ;;
    *) vals="" ;;
    esac
    for val in $vals "$lo" "$hi"; do
        [ "$val" = - ] && continue
        refuse "$opt" "$tool" "$@" "$opt" "$val"
    done
    refuse "$opt" "$tool" "$@" "$opt" ""
    refuse "$opt" "$tool" "$@" "$opt"          # no value at all: the option is last
}

gen_out="$tmp/out/a.svol"
#            tool    kind   option        below   above
check_option svo-gen int    --res         0       65537                 -o "$gen_out"
check_option svo-gen triple --dims        0,1,1   1,65537,1             -o "$gen_out"
check_option svo-gen int    --octaves     0       33                    --res 8 -o "$gen_out"
check_option svo-gen real   --persistence 0       1e7                   --res 8 -o "$gen_out"
check_option svo-gen real   --scale       0       1e7                   --res 8 -o "$gen_out"
check_option svo-gen real   --low         -1e31   1e31                  --res 8 -o "$gen_out"
check_option svo-gen real   --high        -1e31   1e31                  --res 8 -o "$gen_out"
check_option svo-gen real   --threshold   -1      1e31                  --res 8 -o "$gen_out"
check_option svo-gen triple --offset      -1e10,0,0 0,0,1e10            --res 8 -o "$gen_out"
check_option svo-gen int    --seed        -1      2147483648            --res 8 -o "$gen_out"
check_option svo-gen triple --voxel-size  0       1,-1,1                --res 8 -o "$gen_out"
check_option svo-gen int    --threads     0       1025                  --res 8 -o "$gen_out"
check_option svo-gen word   --kernel      sse9    -                     --res 8 -o "$gen_out"

"$bindir/svo-gen" --res 16 -q -o "$tmp/in.svol" || fail "svo-gen --res 16 failed"
"$bindir/svo-pack" "$tmp/in.svol" -q -o "$tmp/in.svo" || fail "svo-pack failed"
pack_out="$tmp/out/a.svo"
check_option svo-pack real  --threshold   -1      1e39                  "$tmp/in.svol" -o "$pack_out"
check_option svo-pack real  --tolerance   -1      1e39                  "$tmp/in.svol" -o "$pack_out"
check_option svo-pack int   --max-depth   0       17                    "$tmp/in.svol" -o "$pack_out"
refuse --max-depth svo-pack "$tmp/in.svol" -o "$pack_out" --max-depth 5   # the tree is 4 deep
refuse -o svo-pack "$tmp/in.svol" -o
refuse .svo svo-pack "$tmp/in.svol" -o "$tmp/out/a.svol"

if [ -x "$bindir/svo-view" ]; then
    v="svo-view" # (check_option and refuse use other names)
    svo="$tmp/in.svo"
    shot="$tmp/out/s.png"
    check_option $v word   --size        0x10    16385x10  --headless --cpu --screenshot "$shot" "$svo"
    for s in 10 10x 10x10x10 x10 -5x5 5x-5 1e3x10 10x1.5 nanxnan 99999999999x1; do
        refuse --size $v --headless --cpu --screenshot "$shot" --size "$s" "$svo"
    done
    check_option $v real   --volume-size 0       1e10      --headless --cpu --screenshot "$shot" "$svo"
    check_option $v real   --sigma-scale 0       1e31      --headless --cpu --screenshot "$shot" "$svo"
    check_option $v real   --step        0       1e7       --headless --cpu --screenshot "$shot" "$svo"
    check_option $v triple --eye         0,0,1e10 -1e10,0,0 --headless --cpu --screenshot "$shot" "$svo"
    check_option $v triple --target      0,0,1e10 -1e10,0,0 --headless --cpu --screenshot "$shot" "$svo"
    check_option $v triple --light       0,0,1e10 -1e10,0,0 --headless --cpu --screenshot "$shot" "$svo"
    check_option $v real   --fov         0       180       --headless --cpu --screenshot "$shot" "$svo"
    check_option $v int    --frames      0       100001    --headless --cpu --screenshot "$shot" "$svo"
    check_option $v int    --threads     -1      257       --headless --cpu --screenshot "$shot" "$svo"
    check_option $v int    --tile        7       16385     --headless --cpu --screenshot "$shot" "$svo"
    for o in --mode --traversal --composite --filter; do
        check_option $v word "$o" bogus - --headless --cpu --screenshot "$shot" "$svo"
    done
    # An image too large for memory: refused before rendering, with the bytes it needs.
    runner="timeout 60"
    refuse --size $v --headless --cpu --size 16384x16384 --screenshot "$shot" "$svo"
    runner=""
    grep -q "bytes\|GiB" "$tmp/stderr" || fail "svo-view --size 16384x16384: no memory figure: $(cat "$tmp/stderr")"
    refuse --bogus $v --bogus "$svo"
    refuse --headless $v --headless=3 "$svo"
fi

# Unknown options, bad combinations.
refuse --bogus svo-gen --bogus --res 8 -o "$gen_out"
refuse --bogus svo-pack --bogus "$tmp/in.svol" -o "$pack_out"
refuse --bogus svo-info --bogus "$tmp/in.svo"
refuse --json svo-info --json=1 "$tmp/in.svo"
refuse -Z svo-gen -Z --res 8 -o "$gen_out"
refuse -Z svo-pack -Z "$tmp/in.svol" -o "$pack_out"
refuse "--res and --dims" svo-gen --res 8 --dims 8,8,8 -o "$gen_out"
refuse "low 5" svo-gen --res 8 --low 5 --high 1 -o "$gen_out"

# Requests too large for memory: refused up front (the timeout in refuse() is 60 s; a
# generator that started would take hours) with the bytes they would need.
runner="timeout 60"
for req in "--res 65536" "--dims 65536,65536,4096" "--dims 65536,65536,65536"; do
    # shellcheck disable=SC2086
    refuse bytes svo-gen $req -o "$gen_out"
    grep -q -E "[0-9]+ bytes|[0-9.]+ [GTP]iB" "$tmp/stderr" ||
        fail "svo-gen $req: no memory figure in: $(cat "$tmp/stderr")"
done
runner=""

# --help everywhere: exit 0, the usage on stdout, nothing on stderr.
for t in svo-gen svo-pack svo-info svo-view; do
    [ -x "$bindir/$t" ] || continue
    for h in --help -h; do
        [ "$t" = svo-view ] && [ "$h" = -h ] && continue
        checks=$((checks + 1))
        "$bindir/$t" $h >"$tmp/stdout" 2>"$tmp/stderr"
        rc=$?
        if [ $rc -ne 0 ] || [ -s "$tmp/stderr" ] || ! grep -q -i "usage" "$tmp/stdout"; then
            fail "$t $h: exit $rc, stdout $(wc -c <"$tmp/stdout") bytes, stderr: $(cat "$tmp/stderr")"
        fi
    done
done

echo "test_cli_hostile: $checks checks, $fails failed"
if [ $fails -eq 0 ]; then rm -rf "$tmp"; exit 0; fi
exit 1
