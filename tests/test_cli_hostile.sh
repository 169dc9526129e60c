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
    # Each output's name says its format (any case); --stats also takes - (stdout).
    refuse "--screenshot: '$tmp/out/o.jpg' must end in .png" $v --headless --cpu --screenshot "$tmp/out/o.jpg" "$svo"
    refuse "--optical-depth: '$tmp/out/o.png' must end in .pfm" $v --headless --cpu --optical-depth "$tmp/out/o.png" "$svo"
    refuse "--stats: '$tmp/out/o.txt' must end in .json" $v --headless --cpu --stats "$tmp/out/o.txt" "$svo"
    refuse "--screenshot: '$tmp/out/png' must end in .png" $v --headless --cpu --screenshot "$tmp/out/png" "$svo"
    # Headless with nothing to write is refused, saying which options write.
    refuse "--headless needs an output: --screenshot FILE.png, --optical-depth FILE.pfm, --stats FILE.json or --json" \
        $v --headless --cpu "$svo"
    # --json owns stdout; it needs --headless, like --stats.
    refuse "--stats -: not allowed with --json" $v --headless --cpu --json --stats - "$svo"
    refuse "--json: only with --headless" $v --json "$svo"
    cp "$svo" "$tmp/PYRO.SVO"
    checks=$((checks + 1))
    "$bindir/$v" --headless --cpu --size 8x8 --screenshot "$tmp/O.PNG" --optical-depth "$tmp/D.Pfm" \
        --stats "$tmp/S.JSON" "$tmp/PYRO.SVO" >/dev/null 2>"$tmp/stderr" &&
        [ -s "$tmp/O.PNG" ] && [ -s "$tmp/D.Pfm" ] && [ -s "$tmp/S.JSON" ] ||
        fail "svo-view with upper-case extensions: $(cat "$tmp/stderr")"
    checks=$((checks + 1))
    "$bindir/$v" --headless --cpu --size 8x8 --stats - "$svo" >"$tmp/stdout" 2>"$tmp/stderr" &&
        grep -q '"frames"' "$tmp/stdout" || fail "svo-view --stats -: $(cat "$tmp/stderr")"
    checks=$((checks + 1))
    "$bindir/$v" --headless --cpu --size 8x8 --screenshot - "$svo" >"$tmp/stdout" 2>"$tmp/stderr" &&
        [ "$(head -c 4 "$tmp/stdout" | tail -c 3)" = PNG ] || fail "svo-view --screenshot -: $(cat "$tmp/stderr")"
    rm -f "$tmp/O.PNG" "$tmp/D.Pfm" "$tmp/S.JSON" ./-
fi

# Unknown options, bad combinations.
refuse --bogus svo-gen --bogus --res 8 -o "$gen_out"
refuse --bogus svo-pack --bogus "$tmp/in.svol" -o "$pack_out"
refuse --bogus svo-info --bogus "$tmp/in.svo"
refuse --json svo-info --json=1 "$tmp/in.svo"
refuse "--json: not allowed with -o -" svo-pack "$tmp/in.svol" -o - --json
refuse -Z svo-gen -Z --res 8 -o "$gen_out"
refuse -Z svo-pack -Z "$tmp/in.svol" -o "$pack_out"
refuse "--res and --dims" svo-gen --res 8 --dims 8,8,8 -o "$gen_out"
refuse "low 5" svo-gen --res 8 --low 5 --high 1 -o "$gen_out"
# The ranges quoted are the real ones: --res 0 says the formats' axis limit.
refuse "--res: 0 is out of range (allowed: 1..65536)" svo-gen --res 0 -o "$gen_out"
refuse "--res: 'abc' is not an integer (allowed: 1..65536)" svo-gen --res abc -o "$gen_out"
refuse "--dims: 0 is out of range (allowed: 1..65536)" svo-gen --dims 0,8,8 -o "$gen_out"
refuse "--octaves: 0 is out of range (allowed: 1..32)" svo-gen --res 8 --octaves 0 -o "$gen_out"
refuse "--threads: 0 is out of range (allowed: 1..1024)" svo-gen --res 8 --threads 0 -o "$gen_out"
refuse "--seed: -1 is out of range (allowed: 0..2147483647)" svo-gen --res 8 --seed -1 -o "$gen_out"
refuse "--max-depth: 17 is out of range (allowed: 1..16)" svo-pack "$tmp/in.svol" -o "$pack_out" --max-depth 17
refuse "--max-depth 5: this volume's tree is 4 deep (allowed: 1..4)" svo-pack "$tmp/in.svol" -o "$pack_out" --max-depth 5
# No arguments at all is a usage error for every tool.
for t in svo-gen svo-pack svo-info svo-view; do
    [ -x "$bindir/$t" ] && refuse "$t" $t
done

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

# --help and -h everywhere: exit 0, the usage on stdout, nothing on stderr, and the exit
# codes (the same three for every tool) documented.
for t in svo-gen svo-pack svo-info svo-view; do
    [ -x "$bindir/$t" ] || continue
    for h in --help -h; do
        checks=$((checks + 1))
        "$bindir/$t" $h >"$tmp/stdout" 2>"$tmp/stderr"
        rc=$?
        if [ $rc -ne 0 ] || [ -s "$tmp/stderr" ] || ! grep -q -i "usage" "$tmp/stdout"; then
            fail "$t $h: exit $rc, stdout $(wc -c <"$tmp/stdout") bytes, stderr: $(cat "$tmp/stderr")"
        fi
        checks=$((checks + 1))
        grep -q "^Exit status: 0 " "$tmp/stdout" && grep -q "1 a file" "$tmp/stdout" &&
            grep -q "2 a usage error" "$tmp/stdout" || fail "$t $h: the exit codes are not documented"
    done
done

# --version everywhere: "TOOL X.Y.Z", the project's version from CMake, then OpenVDB's in
# the tools that link the bridge (svo-gen, svo-pack, svo-info, when it is built).
version=$(sed -n 's/^project(svo VERSION \([0-9.]*\).*/\1/p' "${SVO_SOURCE_DIR:?}/CMakeLists.txt")
checks=$((checks + 1))
[ -n "$version" ] || fail "no project(svo VERSION ...) in CMakeLists.txt"
has_vdb=0
"$bindir/svo-gen" --res 8 -q -o "$tmp/probe.vdb" 2>/dev/null && has_vdb=1
for t in svo-gen svo-pack svo-info svo-view; do
    [ -x "$bindir/$t" ] || continue
    checks=$((checks + 1))
    "$bindir/$t" --version >"$tmp/stdout" 2>"$tmp/stderr"
    rc=$?
    first=$(head -n 1 "$tmp/stdout")
    if [ $rc -ne 0 ] || [ -s "$tmp/stderr" ] || [ "$first" != "$t $version" ]; then
        fail "$t --version: exit $rc, '$first' (wanted '$t $version'): $(cat "$tmp/stderr")"
    fi
    if [ $has_vdb = 1 ] && [ $t != svo-view ]; then
        checks=$((checks + 1))
        sed -n 2p "$tmp/stdout" | grep -q '^OpenVDB [0-9][0-9.]* ' ||
            fail "$t --version: no OpenVDB line: $(cat "$tmp/stdout")"
    fi
done

# Messages about files: the system's reason for a missing file or a directory, never
# "unknown magic"; a file of another kind gets the command that would work; exit 1.
# expect_file WORD TOOL ARGS...: exit 1, one line on stderr containing WORD.
expect_file() {
    word=$1 tool=$2
    shift 2
    checks=$((checks + 1))
    "$bindir/$tool" "$@" >/dev/null 2>"$tmp/stderr"
    rc=$?
    if [ $rc -ne 1 ]; then
        fail "$tool $*: exit $rc, wanted 1: $(cat "$tmp/stderr")"
    elif [ "$(wc -l <"$tmp/stderr")" -ne 1 ]; then
        fail "$tool $*: $(wc -l <"$tmp/stderr") lines on stderr: $(cat "$tmp/stderr")"
    elif ! grep -q -F -e "$word" "$tmp/stderr"; then
        fail "$tool $*: message lacks '$word': $(cat "$tmp/stderr")"
    fi
}
mkdir "$tmp/dir"
# A NanoVDB file is known by its magic ("NanoVDB0", the uint64 NANOVDB_MAGIC_NUMBER), not
# by its name.
printf 'NanoVDB0\0\0\0\0\0\0\0\0' >"$tmp/teapot.nvdb"
cp "$tmp/teapot.nvdb" "$tmp/teapot.bin"
nano="a NanoVDB file, which these tools do not read; convert it to .vdb first (nanovdb_convert"
for t in svo-info svo-pack svo-gen svo-view; do
    [ -x "$bindir/$t" ] || continue
    case $t in
    svo-info | svo-view) pre="" post="" ;;
    svo-pack) pre="" post="-o $tmp/out/a.svo" ;;
    svo-gen) pre="--import" post="-o $tmp/out/a.svol" ;;
    esac
    # shellcheck disable=SC2086
    {
        expect_file "$t: $tmp/nosuch.svo: No such file or directory" $t $pre "$tmp/nosuch.svo" $post
        expect_file "$t: $tmp/dir: Is a directory" $t $pre "$tmp/dir" $post
        expect_file "$t: $tmp/teapot.nvdb: $nano $tmp/teapot.nvdb $tmp/teapot.vdb" $t $pre "$tmp/teapot.nvdb" $post
        expect_file "$t: $tmp/teapot.bin: $nano" $t $pre "$tmp/teapot.bin" $post
    }
done
expect_file "then: svo-pack $tmp/teapot.vdb -o $tmp/out/a.svo" svo-pack "$tmp/teapot.nvdb" -o "$tmp/out/a.svo"
if [ -x "$bindir/svo-view" ]; then
    expect_file "svo-view: $tmp/in.svol: a volume (.svol); pack it first: svo-pack $tmp/in.svol -o $tmp/in.svo" \
        svo-view "$tmp/in.svol"
    expect_file "then: svo-pack $tmp/teapot.vdb -o $tmp/teapot.svo" svo-view "$tmp/teapot.nvdb"
    if [ $has_vdb = 1 ]; then
        cp "$tmp/probe.vdb" "$tmp/X.VDB"
        expect_file "svo-view: $tmp/X.VDB: an OpenVDB file; pack it first: svo-pack $tmp/X.VDB -o $tmp/X.svo" \
            svo-view "$tmp/X.VDB"
    fi
fi

echo "test_cli_hostile: $checks checks, $fails failed"
if [ $fails -eq 0 ]; then rm -rf "$tmp"; exit 0; fi
exit 1
