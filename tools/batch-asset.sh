#!/bin/sh
# tools/batch-asset.sh - the per-asset half of the batch pipeline, shared by tools/batch.mk
# (make) and tools/batch-slurm.sh (Slurm job arrays): both call the same stage commands
# below, so their outputs are the same bytes by construction.
#
#   batch-asset.sh check MANIFEST              validate; print LINE<TAB>NAME per asset
#   batch-asset.sh array MANIFEST              the asset lines as a --array spec (3-6,9)
#   batch-asset.sh prepare MANIFEST OUT        validate, refresh every asset's stamps and
#                                              OUT/.batch/assets.mk (what batch.mk includes)
#   batch-asset.sh gen|pack|thumb NAME OUT     one stage of one asset, from its stamps
#   batch-asset.sh build MANIFEST LINE OUT     the asset on manifest line LINE, all stages
#                                              (a Slurm array task)
#   batch-asset.sh summary MANIFEST OUT        OUT/summary.csv and OUT/summary.json
#
# Manifest: one asset per line, '#' starts a comment, blank lines are ignored:
#   NAME: gen SVO-GEN-OPTIONS [| pack SVO-PACK-OPTIONS] [| view SVO-VIEW-OPTIONS]
#   NAME: import FILE [IMPORT-OPTIONS] [| pack ...] [| view ...]   (svo-gen --import FILE)
# NAME is [A-Za-z0-9_.-]+ (not starting with '.', not "summary"), unique in the manifest.
# A relative FILE is relative to the manifest's folder. Options are plain words (letters,
# digits and _ . , / = + @ -): no quotes, no shell.
#
# Outputs of asset NAME in OUT: NAME.svol (the volume), NAME.svo (the packed octree),
# NAME.png (the thumbnail, when svo-view exists), NAME.json (its figures; no times, no
# paths: the same bytes on every run). OUT/.batch/ holds the stamps (one per stage, the
# stage's text, rewritten only when it changes), the tools' raw reports, logs, times and
# NAME.STAGE.err for a failed stage. Every file is written to a temporary name in its own
# folder and renamed, and each stage renames its make target last: an interrupted run
# leaves old or new files, never half of one, and a rerun finishes the rest.
#
# Environment: SVO_BIN (folder of svo-gen/svo-pack; default: $SVO_BUILD_DIR/bin, else
# build/bin beside this script), SVO_VIEW (svo-view; default SVO_BIN/svo-view),
# SVO_THUMBNAILS (auto: when svo-view exists; yes: required; no: none), SVO_THREADS
# (svo-gen/svo-view --threads; outputs are the same bytes for any value).
set -u

here=$(cd "$(dirname "$0")" && pwd)
bin="${SVO_BIN:-${SVO_BUILD_DIR:-$here/../build}/bin}"
view="${SVO_VIEW:-$bin/svo-view}"
thumbs="${SVO_THUMBNAILS:-auto}"
# Thumbnails render on the CPU (the viewer's shader code compiled as C): the same bytes
# on every node, GPU or not, in about 0.1 s at this size.
view_defaults="--headless --cpu --size 160x120"

die() { echo "batch: $*" >&2; exit 2; }

# atomic_write FILE: stdin to FILE through a temporary file in FILE's folder.
atomic_write() {
    _t="$1.tmp.$$"
    cat >"$_t" && mv -f "$_t" "$1" || { rm -f "$_t"; return 1; }
}

# put FILE TEXT: atomic_write without the cat.
put() { printf '%s\n' "$2" >"$1.tmp.$$" && mv -f "$1.tmp.$$" "$1" || { rm -f "$1.tmp.$$"; return 1; }; }

# stamp FILE TEXT: FILE holds TEXT; rewritten (so its mtime moves) only when TEXT changed.
stamp() {
    # One-line stamps: compared with the read builtin (no process per stamp).
    if [ -f "$1" ] && IFS= read -r _cur <"$1" && [ "$_cur" = "$2" ]; then return 0; fi
    put "$1" "$2"
}


now() { date +%s%N; } # nanoseconds, integer (64-bit shell arithmetic)
elapsed() { _ms=$((($(now) - $1) / 1000000)); printf '%d.%03d' $((_ms / 1000)) $((_ms % 1000)); }


# parse MANIFEST: LINE<TAB>NAME<TAB>SOURCE<TAB>PACK<TAB>VIEW per asset, sources and stages
# normalised (single spaces, import path made absolute against the manifest's folder).
# Every problem is reported as MANIFEST:LINE: message; exit 2 when there is one.
parse() {
    [ -f "$1" ] || die "$1: no such manifest"
    mdir=$(cd "$(dirname "$1")" && pwd)
    awk -v m="$1" -v mdir="$mdir" '
    function err(msg) { printf "%s:%d: %s\n", m, NR, msg > "/dev/stderr"; bad = 1 }
    function trim(s) { gsub(/^[ \t]+|[ \t]+$/, "", s); gsub(/[ \t]+/, " ", s); return s }
    # forbid(CLAUSE, STAGE, LIST): options the pipeline sets itself.
    function forbid(c, st, list,   n, w, i, o, k, p) {
        n = split(c, w, " "); k = split(list, p, " ")
        for (i = 2; i <= n; i++) {
            o = w[i]; sub(/=.*/, "", o)
            for (j = 1; j <= k; j++) if (o == p[j]) { err(st ": " o " is set by the pipeline"); return 0 }
        }
        return 1
    }
    {
        sub(/\r$/, ""); line = $0; sub(/#.*/, "", line); line = trim(line)
        if (line == "") next
        c = index(line, ":")
        if (c == 0) { err("expected NAME: gen|import ..."); next }
        name = trim(substr(line, 1, c - 1)); rest = trim(substr(line, c + 1))
        if (name !~ /^[A-Za-z0-9_.-]+$/ || name ~ /^\./ || name == "summary") {
            err("bad asset name \"" name "\" (letters, digits, _ . -; not starting with .; not summary)"); next
        }
        if (name in seen) { err("asset \"" name "\" already named on line " seen[name]); next }
        seen[name] = NR
        if (match(rest, /[^A-Za-z0-9_.,\/=+@ |-]/)) {
            err(name ": character \"" substr(rest, RSTART, 1) "\" not allowed (plain words only)"); next
        }
        n = split(rest, cl, "|"); src = ""; pack = "pack"; view = "view"; ok = 1; stage = 0
        for (i = 1; i <= n; i++) {
            t = trim(cl[i]); split(t, w, " ")
            if (t == "") { err(name ": empty stage"); ok = 0; break }
            if (i == 1) {
                if (w[1] == "gen") {
                    ok = forbid(t, name ": gen", "-o --output --json -q --quiet --import -h --help")
                } else if (w[1] == "import") {
                    if (w[2] == "" || w[2] ~ /^-/) { err(name ": import needs a file"); ok = 0; break }
                    if (w[2] !~ /^\//) { p = mdir "/" w[2]; sub(/^[^ ]+ [^ ]+/, "import " p, t) }
                    ok = forbid(t, name ": import", "-o --output --json -q --quiet --import -h --help")
                } else { err(name ": the first stage is gen or import, not \"" w[1] "\""); ok = 0; break }
                src = t
            } else if (w[1] == "pack" && stage < 1) {
                stage = 1; pack = t; ok = forbid(t, name ": pack", "-o --output --json -q --quiet -h --help")
            } else if (w[1] == "view" && stage < 2) {
                stage = 2; view = t
                ok = forbid(t, name ": view", "--headless --gpu --screenshot --stats --optical-depth --frames --help")
            } else { err(name ": stage \"" w[1] "\" unknown or out of order (gen|import, then pack, then view)"); ok = 0; break }
            if (!ok) break
        }
        if (ok) printf "%d\t%s\t%s\t%s\t%s\n", NR, name, src, pack, view
    }
    END { if (NR == 0 || bad) exit 2 }' "$1"
}

parsed() { # parsed MANIFEST: parse once, or exit 2 with the errors already printed
    _p=$(parse "$1") || exit 2
    [ -n "$_p" ] || die "$1: no assets"
    printf '%s\n' "$_p"
}

# stamps OUT LINE NAME SOURCE PACK VIEW MANIFEST: one asset's stamps.
stamps() {
    d="$1/.batch"
    mkdir -p "$d" || exit 1
    stamp "$d/$3.gen" "$4" && stamp "$d/$3.pack" "$5" && stamp "$d/$3.view" "$6" &&
        stamp "$d/$3.where" "$7:$2" || die "cannot write the stamps of $3 in $d"
}

thumbs_on() {
    case $thumbs in
    no) return 1 ;;
    yes) [ -x "$view" ] || die "thumbnails need svo-view, not found at $view (build with -DSVO_WITH_VIEWER=ON, or SVO_THUMBNAILS=no)"; return 0 ;;
    *) [ -x "$view" ] ;;
    esac
}

# fail NAME OUT STAGE [LABEL]: record and report the stage's error (last line of its log),
# named LABEL (default STAGE: the gen stage of an import line says "import"), remove what
# this stage and the later ones had made from an older line (no stale output passes for
# this one's); exit 1.
fail() {
    case $3 in
    gen) rm -f "$2/$1.svol" "$2/$1.svo" "$2/$1.png" "$2/$1.json" "$2/.batch/$1.gen.json" "$2/.batch/$1.pack.json" ;;
    pack) rm -f "$2/$1.svo" "$2/$1.png" "$2/$1.json" "$2/.batch/$1.pack.json" ;;
    thumb) rm -f "$2/$1.png" ;;
    esac
    msg=$(grep -v '^[[:space:]]*$' "$2/.batch/$1.$3.log" 2>/dev/null | tail -n 1)
    [ -n "$msg" ] || msg="exit status $rc"
    where=$(cat "$2/.batch/$1.where" 2>/dev/null || echo "?")
    printf '%s\n' "$where: $1: ${4:-$3} failed: $msg" | atomic_write "$2/.batch/$1.$3.err"
    echo "batch: FAILED $where: $1: ${4:-$3}: $msg" >&2
    exit 1
}

# On exit, the stage's temporary files: ours end in .tmp.$$ (a subshell keeps $$), the
# tools' in .tmp.XXXXXX (mkstemp); one stage of an asset runs at a time.
cleanup_tmp() {
    [ -n "${tmpf:-}" ] && rm -f "$tmpf"
    [ -n "${tmp_asset:-}" ] || return 0
    _p="$tmp_dir/.$tmp_name.tmp.$$.png"
    rm -f "$tmp_asset".*.tmp.$$ "$tmp_dir/.batch/$tmp_name".*.tmp.$$ "$_p" "$_p".tmp.?????? \
        "$tmp_asset".svol.tmp.?????? "$tmp_asset".svo.tmp.??????
}
trap 'cleanup_tmp' EXIT
trap 'cleanup_tmp; trap - EXIT; exit 130' INT TERM HUP

stage() { # stage gen|pack|thumb NAME OUT
    st=$1 name=$2 out=$3 b="$3/.batch/$2"
    tmp_asset="$out/$name" tmp_dir=$out tmp_name=$name
    [ -f "$b.gen" ] || die "$name: no stamps in $out/.batch (run prepare or build first)"
    threads=""
    [ -n "${SVO_THREADS:-}" ] && threads="--threads $SVO_THREADS"
    t0=$(now)
    case $st in
    gen)
        # shellcheck disable=SC2086  # the stamps hold validated plain words
        read -r _l <"$b.gen"; set -- $_l
        label=$1
        if [ "$1" = import ]; then
            shift; src="--import $*"; threads=""
        else
            shift; src="$*"
        fi
        printf 'batch: %-6s%s\n' "$label" "$name" >&2
        tmpf="$b.gen.json.tmp.$$"
        # shellcheck disable=SC2086
        "$bin/svo-gen" $src $threads -o "$out/$name.svol" --json --quiet >"$tmpf" 2>"$b.gen.log"
        rc=$?; [ $rc -eq 0 ] || fail "$name" "$out" gen "$label"
        [ ! -e "$b.gen.err" ] || rm -f "$b.gen.err"
        put "$b.gen.time" "$(elapsed "$t0")"
        mv -f "$tmpf" "$b.gen.json" # the make target, last
        ;;
    pack)
        echo "batch: pack  $name" >&2
        read -r _l <"$b.pack"; set -- $_l; shift
        tmpf="$b.pack.json.tmp.$$"
        "$bin/svo-pack" "$out/$name.svol" -o "$out/$name.svo" "$@" --json --quiet >"$tmpf" 2>"$b.pack.log"
        rc=$?; [ $rc -eq 0 ] || fail "$name" "$out" pack
        figures "$name" "$out" "$tmpf" | atomic_write "$out/$name.json" || { rc=1; fail "$name" "$out" pack; }
        [ ! -e "$b.pack.err" ] || rm -f "$b.pack.err"
        put "$b.pack.time" "$(elapsed "$t0")"
        mv -f "$tmpf" "$b.pack.json"
        ;;
    thumb)
        echo "batch: thumb $name" >&2
        [ -x "$view" ] || { echo "thumbnails need svo-view, not found at $view" >"$b.thumb.log"; rc=1; fail "$name" "$out" thumb; }
        read -r _l <"$b.view"; set -- $_l; shift
        tmpf="$out/.$name.tmp.$$.png"
        # shellcheck disable=SC2086
        "$view" $view_defaults $threads "$@" --screenshot "$tmpf" "$out/$name.svo" >"$b.thumb.log" 2>&1
        rc=$?; [ $rc -eq 0 ] && [ -s "$tmpf" ] || fail "$name" "$out" thumb
        [ ! -e "$b.thumb.err" ] || rm -f "$b.thumb.err"
        put "$b.thumb.time" "$(elapsed "$t0")"
        mv -f "$tmpf" "$out/$name.png"
        ;;
    esac
    tmpf=""
}

# figures NAME OUT PACK_REPORT: NAME.json - what the reports say, minus times and paths.
figures() {
    awk -v name="$1" -v src="$(cut -d' ' -f1 "$2/.batch/$1.gen")" \
        -v svol="$(stat -c %s "$2/$1.svol")" -v svo="$(stat -c %s "$2/$1.svo")" '
    # v(K): the value of field K in the current report: a scalar, or an array as [a, b].
    function v(k,   r) {
        if (!match($0, "\"" k "\": *(\\[[^]]*\\]|[^],}[]*)")) return ""
        r = substr($0, RSTART, RLENGTH); sub(/^[^:]*: */, "", r); gsub(/, */, ", ", r); return r
    }
    FILENAME == ARGV[1] { mn = v("min"); mx = v("max"); me = v("mean"); next }
    {
        vox = v("voxels"); sk = v("empty_voxels")
        printf "{\"name\": \"%s\", \"source\": \"%s\", \"dims\": %s, \"depth\": %s, \"voxels\": %s, \"active\": %s, \"empty\": %s, \"empty_share\": %.6f, ",
            name, src, v("dims"), v("depth"), vox, v("active_voxels"), sk, (vox > 0 ? sk / vox : 0)
        if (mn != "") printf "\"min\": %s, \"max\": %s, \"mean\": %s, ", mn, mx, me
        printf "\"ints\": %s, \"array_bytes\": %s, \"parents\": %s, \"leaves\": %s, \"empties\": %s, \"leaves_at_level\": %s, \"svol_bytes\": %s, \"svo_bytes\": %s}\n",
            v("ints"), v("array_bytes"), v("parents"), v("leaves"), v("empties"), v("leaves_at_level"), svol, svo
    }' "$2/.batch/$1.gen.json" "$3"
}

# summary MANIFEST OUT: a row per asset, in manifest order; times in the last 3 columns.
# One awk over every asset's files.
summary() {
    list=$(parsed "$1") || exit 2
    out=$2
    mkdir -p "$out" || exit 1
    th=0
    thumbs_on && th=1
    printf '%s\n' "$list" | awk -F'\t' -v out="$out" -v th=$th -v csvf="$out/summary.csv.tmp.$$" \
        -v jsonf="$out/summary.json.tmp.$$" '
    # slurp(F): the file'\''s text ("" when absent); has(F): it exists.
    function slurp(f,   l, r, n) { r = ""; n = 0; while ((getline l < f) > 0) r = r (n++ ? "\n" : "") l; close(f); return r }
    function has(f,   l, r) { r = (getline l < f) >= 0; close(f); return r }
    function g(j, k,   r) { if (!match(j, "\"" k "\": *[^,}]*")) return ""
        r = substr(j, RSTART, RLENGTH); sub(/^[^:]*: */, "", r); return r }
    function first(s) { sub(/\n.*/, "", s); return s }
    BEGIN { print "name,status,source,dims,voxels,active,empty_share,depth,ints,array_bytes,svo_bytes,thumbnail,message,gen_s,pack_s,thumb_s" > csvf
            printf "[\n" > jsonf }
    {
        name = $2; b = out "/.batch/" name; kind = $3; sub(/ .*/, "", kind)
        n++; status = "ok"; msg = ""; png = ""
        errs = slurp(b ".gen.err") slurp(b ".pack.err")
        if (th) { errs = errs slurp(b ".thumb.err"); if (has(out "/" name ".png")) png = name ".png" }
        if (errs != "") { status = "failed"; msg = first(errs) }
        else if (!has(out "/" name ".json") || !has(b ".pack.json")) { status = "missing"; msg = "not built yet" }
        if (status != "ok") { nfail++; failed = failed "\n  " msg }
        tg = slurp(b ".gen.time"); tp = slurp(b ".pack.time"); tt = (png != "") ? slurp(b ".thumb.time") : ""
        if (status == "ok") {
            j = slurp(out "/" name ".json")
            d = j; sub(/.*"dims": \[/, "", d); sub(/\].*/, "", d); gsub(/, /, "x", d)
            row = name ",ok," kind "," d "," g(j, "voxels") "," g(j, "active") "," g(j, "empty_share") "," \
                  g(j, "depth") "," g(j, "ints") "," g(j, "array_bytes") "," g(j, "svo_bytes") "," png ",,"
            body = j; sub(/}$/, "", body)
        } else {
            m = msg; gsub(/"/, "\"\"", m)
            row = name "," status "," kind ",,,,,,,,,,\"" m "\","
            m = msg; gsub(/[\\"]/, "\\\\&", m)
            body = "{\"name\": \"" name "\", \"source\": \"" kind "\", \"message\": \"" m "\""
        }
        print row tg "," tp "," tt > csvf
        printf "%s  %s, \"status\": \"%s\", \"thumbnail\": \"%s\", \"seconds\": {\"gen\": %s, \"pack\": %s, \"thumb\": %s}}",
            (n > 1 ? ",\n" : ""), body, status, png, (tg == "" ? "null" : tg), (tp == "" ? "null" : tp), (tt == "" ? "null" : tt) > jsonf
    }
    END {
        printf "\n]\n" > jsonf
        if (close(csvf) || close(jsonf)) exit 1
        printf "batch: %d assets, %d ok, %d not ok; %s/summary.csv\n", n, n - nfail, nfail, out > "/dev/stderr"
        if (nfail) printf "batch: not ok:%s\n", failed > "/dev/stderr"
    }' && mv -f "$out/summary.csv.tmp.$$" "$out/summary.csv" && mv -f "$out/summary.json.tmp.$$" "$out/summary.json" ||
        { rm -f "$out/summary.csv.tmp.$$" "$out/summary.json.tmp.$$"; die "cannot write the summary in $out"; }
    if [ $th -eq 0 ] && [ "$thumbs" = auto ]; then
        echo "batch: no thumbnails: they need svo-view, not found at $view (build with -DSVO_WITH_VIEWER=ON)" >&2
    fi
    return 0
}

cmd=${1:-}
[ $# -gt 0 ] && shift
case $cmd in
check)
    [ $# -eq 1 ] || die "usage: batch-asset.sh check MANIFEST"
    parsed "$1" | cut -f1,2
    ;;
array)
    [ $# -eq 1 ] || die "usage: batch-asset.sh array MANIFEST"
    parsed "$1" | cut -f1 | awk '
        function put() { s = s (s == "" ? "" : ",") (a == p ? a : a "-" p) }
        NR == 1 { a = p = $1; next } $1 == p + 1 { p = $1; next } { put(); a = p = $1 }
        END { put(); print s }'
    ;;
prepare)
    [ $# -eq 2 ] || die "usage: batch-asset.sh prepare MANIFEST OUT"
    list=$(parsed "$1") || exit 2
    out=$2
    mkdir -p "$out/.batch" || exit 1
    tab=$(printf '\t')
    while IFS="$tab" read -r line name src pack vw; do
        stamps "$out" "$line" "$name" "$src" "$pack" "$vw" "$1"
    done <<EOF
$list
EOF
    # What batch.mk includes: the asset names and each import's input file (a missing one:
    # a phony prerequisite, so that the import runs and fails with the tool's message).
    mk=$(printf '%s\n' "$list" | awk -F'\t' '
        { names = names " " $2; split($3, w, " ")
          if (w[1] == "import")
              printf "$(O)/.batch/%s.gen.json: $(or $(wildcard %s),batch-missing-input)\n", $2, w[2] }
        END { print "BATCH_ASSETS :=" names }')
    [ -f "$out/.batch/assets.mk" ] && [ "$(cat "$out/.batch/assets.mk")" = "$mk" ] ||
        printf "%s\n" "$mk" | atomic_write "$out/.batch/assets.mk" || die "cannot write $out/.batch/assets.mk"
    ;;
gen|pack|thumb)
    [ $# -eq 2 ] || die "usage: batch-asset.sh $cmd NAME OUT"
    stage "$cmd" "$1" "$2"
    ;;
build)
    [ $# -eq 3 ] || die "usage: batch-asset.sh build MANIFEST LINE OUT"
    list=$(parsed "$1") || exit 2
    rec=$(printf '%s\n' "$list" | awk -F'\t' -v l="$2" '$1 == l')
    if [ -z "$rec" ]; then
        total=$(wc -l <"$1")
        [ "$2" -ge 1 ] 2>/dev/null && [ "$2" -le "$total" ] || die "$1: no line $2 (it has $total)"
        echo "batch: $1:$2 is a comment or blank; nothing to build" >&2
        exit 0
    fi
    tab=$(printf '\t')
    IFS="$tab" read -r line name src pack vw <<EOF
$rec
EOF
    stamps "$3" "$line" "$name" "$src" "$pack" "$vw" "$1"
    stage gen "$name" "$3" && stage pack "$name" "$3" || exit 1
    if thumbs_on; then
        stage thumb "$name" "$3"
    elif [ "$thumbs" = auto ]; then
        echo "batch: $name: no thumbnail: thumbnails need svo-view, not found at $view" >&2
    fi
    ;;
summary)
    [ $# -eq 2 ] || die "usage: batch-asset.sh summary MANIFEST OUT"
    summary "$1" "$2"
    ;;
*)
    sed -n '2,14p' "$0" | sed 's/^# \{0,1\}//' >&2
    exit 2
    ;;
esac
