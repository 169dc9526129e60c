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
#   what is there      every output (.svol, .vdb, .svo, --screenshot, --optical-depth,
#                      --stats) through a symbolic link (to a file, dangling, into a
#                      missing directory), to a FIFO and a character device (directly and
#                      through a link), "-" and /proc/self/fd/1 (a pipe, ">>" to a file, a
#                      terminal), onto a directory, socket, block device or a link to a
#                      directory; run as root and, when root, again as uid 65534 (setpriv or
#                      runuser; skipped, saying why, when neither works).
#                      Never the system's /dev entries by name: a regression would replace
#                      them. As root the device is a null node made in the temp dir.
bindir="${SVO_BINARY_DIR:?}/bin"
self="$(cd "$(dirname "$0")" && pwd)/$(basename "$0")"
for t in svo-gen svo-pack svo-info; do
    [ -x "$bindir/$t" ] || { echo "test_safe_output: skipped: $t not built"; exit 77; }
done
fails=0
checks=0
me="test_safe_output"
fail() { echo "$me: FAIL: $*"; fails=$((fails + 1)); }
ok() { checks=$((checks + 1)); }
gen="$bindir/svo-gen" pack="$bindir/svo-pack" info="$bindir/svo-info" view="$bindir/svo-view"

# ---- what is at the output path ------------------------------------------------------------
# produce KIND OUT: the tool that writes KIND, writing OUT (under a timeout: a FIFO that is
# never opened must not hang the test). $d/in holds the inputs.
produce() {
    case $1 in
    svol | vdb) timeout 60 "$gen" --res 16 -q -o "$2" ;;
    svo) timeout 60 "$pack" "$d/in/in.svol" -q -o "$2" ;;
    png) timeout 60 "$view" --headless --cpu --size 16x16 --screenshot "$2" "$d/in/in.svo" ;;
    pfm) timeout 60 "$view" --headless --cpu --size 16x16 --optical-depth "$2" "$d/in/in.svo" ;;
    json) timeout 60 "$view" --headless --cpu --size 16x16 --stats "$2" "$d/in/in.svo" ;;
    esac
}
# same_output KIND REF GOT: the bytes of a run to a plain file. A .vdb holds a random UUID
# (same size, same grids); the stats JSON's frame times, the shadow cache's build time,
# peak memory and its own name (under "outputs") vary (the other lines do not).
same_output() {
    case $1 in
    vdb)
        [ -s "$3" ] && [ "$(wc -c <"$2")" -eq "$(wc -c <"$3")" ] &&
            [ "$("$info" "$2" | tail -n +2)" = "$("$info" "$3" | tail -n +2)" ] ;;
    json)
        grep -q '"nodes_visited"' "$3" &&
            [ "$(grep -v '"frame_ms"\|_seconds"\|"cache_ms"\|"peak_rss_bytes"\|"outputs"' "$2")" = \
                "$(grep -v '"frame_ms"\|_seconds"\|"cache_ms"\|"peak_rss_bytes"\|"outputs"' "$3")" ] ;;
    *) cmp -s "$2" "$3" ;;
    esac
}
no_temp() { # DIR...: no *.tmp.* left in any
    for dd in "$@"; do
        ls -a "$dd" | grep -q -F .tmp. && { fail "$where: temp file left in $dd: $(ls "$dd")"; return; }
    done
}
link_is() { [ -L "$1" ] && [ "$(readlink "$1")" = "$2" ] || fail "$where: $1 is no longer a link to $2"; }
# refused KIND OUT WORD: exit 1, one line naming OUT and WORD.
refused() {
    ok
    produce "$1" "$2" >/dev/null 2>"$d/err"
    rc=$?
    [ $rc -eq 1 ] || fail "$where: exit $rc, wanted 1: $(cat "$d/err")"
    [ "$(wc -l <"$d/err")" -eq 1 ] || fail "$where: $(wc -l <"$d/err") lines: $(cat "$d/err")"
    grep -q -F -e "$2" "$d/err" || fail "$where: the message does not name $2: $(cat "$d/err")"
    grep -q -F -e "$3" "$d/err" || fail "$where: the message does not say '$3': $(cat "$d/err")"
}
# through_fifo KIND FIFO OUT: a reader of FIFO gets what a run to OUT (FIFO or a link to it)
# writes, byte for byte.
through_fifo() {
    ok
    rm -f "$d/got.$1"
    timeout 30 cat "$2" >"$d/got.$1" &
    rpid=$!
    produce "$1" "$3" >/dev/null 2>"$d/err" || fail "$where: exit $?: $(cat "$d/err")"
    wait $rpid || fail "$where: the reader of $2 got nothing (exit $?)"
    [ -p "$2" ] || fail "$where: $2 is no longer a FIFO"
    same_output "$1" "$d/in/ref.$1" "$d/got.$1" || fail "$where: the reader did not get the bytes"
}

# fs_cases DIR: every case in DIR (which it makes), as whoever runs it.
fs_cases() {
    d=$1
    uid=$(id -u)
    mkdir -p "$d/in" "$d/real" || { fail "mkdir $d"; return; }
    "$gen" --res 16 -q -o "$d/in/in.svol" || fail "uid $uid: svo-gen in.svol"
    "$pack" "$d/in/in.svol" -q -o "$d/in/in.svo" || fail "uid $uid: svo-pack in.svo"
    kinds="svol svo"
    "$gen" --res 8 -q -o "$d/in/probe.vdb" 2>/dev/null && kinds="$kinds vdb"
    [ -x "$view" ] && kinds="$kinds png pfm json"
    for k in $kinds; do
        produce $k "$d/in/ref.$k" >/dev/null || fail "uid $uid: reference .$k"
    done
    # A character device: as root a null node made here; otherwise the system's /dev/null,
    # which nobody else can replace.
    dev=/dev/null
    if [ "$uid" -eq 0 ]; then
        dev="$d/null"
        if ! mknod "$dev" c 1 3 2>"$d/err" || ! chmod 666 "$dev" || ! echo x >"$dev"; then
            echo "$me: uid 0: character device cases skipped (a null node in $d: $(cat "$d/err"))"
            dev=
        fi
    fi
    # One socket, hard-linked under each output's name (a shell cannot bind one).
    have_socket=0
    if command -v python3 >/dev/null 2>&1 &&
        python3 -c 'import socket, sys; socket.socket(socket.AF_UNIX).bind(sys.argv[1])' \
            "$d/in/sock" && [ -S "$d/in/sock" ]; then
        have_socket=1
    else
        echo "$me: uid $uid: socket cases skipped (no python3 to bind one; test_atomic has them)"
    fi
    for k in $kinds; do
        # An existing file through a link into another directory.
        where="uid $uid: .$k through a link to a file"
        ok
        printf old >"$d/real/t.$k"
        ln -s real/t.$k "$d/link.$k"
        produce $k "$d/link.$k" >/dev/null 2>"$d/err" || fail "$where: exit $?: $(cat "$d/err")"
        link_is "$d/link.$k" real/t.$k
        same_output $k "$d/in/ref.$k" "$d/real/t.$k" || fail "$where: the target lacks the bytes"
        no_temp "$d" "$d/real"

        where="uid $uid: .$k through a dangling link"
        ok
        ln -s real/new.$k "$d/dangling.$k"
        produce $k "$d/dangling.$k" >/dev/null 2>"$d/err" || fail "$where: exit $?: $(cat "$d/err")"
        link_is "$d/dangling.$k" real/new.$k
        same_output $k "$d/in/ref.$k" "$d/real/new.$k" || fail "$where: the target lacks the bytes"
        no_temp "$d" "$d/real"

        where="uid $uid: .$k through a link into a missing directory"
        ln -s missing/x.$k "$d/nodir.$k"
        refused $k "$d/nodir.$k" "does not exist"
        link_is "$d/nodir.$k" missing/x.$k
        [ ! -e "$d/missing" ] || fail "$where: $d/missing was created"

        if [ -n "$dev" ]; then
            where="uid $uid: .$k through a link to the character device $dev"
            ok
            ln -s "$dev" "$d/dev.$k"
            produce $k "$d/dev.$k" >/dev/null 2>"$d/err" || fail "$where: exit $?: $(cat "$d/err")"
            link_is "$d/dev.$k" "$dev"
            [ -c "$dev" ] || fail "$where: $dev is no longer a character device"
            no_temp "$d"
        fi

        mkfifo "$d/fifo.$k"
        where="uid $uid: .$k to a FIFO"
        through_fifo $k "$d/fifo.$k" "$d/fifo.$k"
        where="uid $uid: .$k through a link to a FIFO"
        ln -s fifo.$k "$d/fifolink.$k"
        through_fifo $k "$d/fifo.$k" "$d/fifolink.$k"
        link_is "$d/fifolink.$k" fifo.$k
        no_temp "$d"

        where="uid $uid: .$k onto a directory"
        mkdir "$d/dir.$k"
        refused $k "$d/dir.$k" "directory"
        [ -d "$d/dir.$k" ] && [ -z "$(ls -A "$d/dir.$k")" ] || fail "$where: the directory changed"
        where="uid $uid: .$k through a link to a directory"
        ln -s dir.$k "$d/dirlink.$k"
        refused $k "$d/dirlink.$k" "directory"
        link_is "$d/dirlink.$k" dir.$k
        [ -z "$(ls -A "$d/dir.$k")" ] || fail "$where: the directory changed"
        if [ $have_socket -eq 1 ]; then
            where="uid $uid: .$k onto a socket"
            ln "$d/in/sock" "$d/sock.$k"
            refused $k "$d/sock.$k" "socket"
            [ -S "$d/sock.$k" ] || fail "$where: $d/sock.$k is no longer a socket"
        fi
        if [ "$uid" -eq 0 ] && mknod "$d/blk.$k" b 7 200 2>/dev/null; then
            where="uid 0: .$k onto a block device"
            refused $k "$d/blk.$k" "block device"
            [ -b "$d/blk.$k" ] || fail "$where: $d/blk.$k is no longer a block device"
        fi
        no_temp "$d"
    done
    [ -x "$view" ] || return

    # Standard output: "-" for the text --stats (no file named "-"), and /proc/self/fd/1
    # through a link for any output, appended to a ">>" file (not replaced) and into a pipe.
    where="uid $uid: --stats -"
    ok
    (cd "$d" && produce json - >"$d/stdout.json" 2>"$d/err") || fail "$where: exit $?: $(cat "$d/err")"
    same_output json "$d/in/ref.json" "$d/stdout.json" || fail "$where: stdout lacks the JSON"
    [ ! -e "$d/-" ] || fail "$where: wrote a file named -"
    for k in json png; do
        where="uid $uid: .$k through a link to /proc/self/fd/1, stdout >> a file"
        ok
        ln -s /proc/self/fd/1 "$d/fd1.$k"
        echo prev >"$d/app.$k"
        produce $k "$d/fd1.$k" >>"$d/app.$k" 2>"$d/err" || fail "$where: exit $?: $(cat "$d/err")"
        link_is "$d/fd1.$k" /proc/self/fd/1
        [ "$(head -n 1 "$d/app.$k")" = prev ] || fail "$where: the file was replaced, not appended to"
        tail -c +6 "$d/app.$k" >"$d/app-tail.$k"
        same_output $k "$d/in/ref.$k" "$d/app-tail.$k" || fail "$where: the file lacks the bytes"
        where="uid $uid: .$k through a link to /proc/self/fd/1, stdout a pipe"
        ok
        { produce $k "$d/fd1.$k" 2>"$d/err" || echo "exit $?" >"$d/rc"; } | cat >"$d/piped.$k"
        [ ! -s "$d/rc" ] || fail "$where: $(cat "$d/rc"): $(cat "$d/err")"
        rm -f "$d/rc"
        same_output $k "$d/in/ref.$k" "$d/piped.$k" || fail "$where: the pipe lacks the bytes"
    done
    # A terminal: the binary --screenshot refused (exit 1, nothing on it), --stats written.
    if command -v script >/dev/null 2>&1 && script -qec true /dev/null >/dev/null 2>&1; then
        where="uid $uid: --screenshot to a terminal"
        ok
        script -qec "'$view' --headless --cpu --size 16x16 --screenshot '$d/fd1.png' '$d/in/in.svo'" \
            /dev/null >"$d/tty.out" 2>&1
        rc=$?
        [ $rc -eq 1 ] || fail "$where: exit $rc, wanted 1: $(cat "$d/tty.out")"
        grep -q terminal "$d/tty.out" || fail "$where: no message about the terminal: $(cat "$d/tty.out")"
        grep -q PNG "$d/tty.out" && fail "$where: PNG bytes reached the terminal"
        where="uid $uid: --stats to a terminal"
        ok
        script -qec "'$view' --headless --cpu --size 16x16 --stats '$d/fd1.json' '$d/in/in.svo'" \
            /dev/null >"$d/tty.out" 2>&1 || fail "$where: exit $?: $(cat "$d/tty.out")"
        grep -q '"nodes_visited"' "$d/tty.out" || fail "$where: the terminal lacks the JSON"
    else
        echo "$me: uid $uid: terminal cases skipped (script(1) cannot open a pseudo-terminal)"
    fi
}

# The unprivileged half: this script, as uid 65534, runs only fs_cases in DIR.
if [ "${1:-}" = --fs-only ]; then
    me="test_safe_output (uid $(id -u))"
    fs_cases "$2"
    echo "$me: $checks checks, $fails failed"
    [ $fails -eq 0 ]
    exit
fi

tmp=$(mktemp -d "${TMPDIR:-/tmp}/svo-safe-out-XXXXXX") || exit 1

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

fs_cases "$tmp/fs"
if [ "$(id -u)" -eq 0 ]; then
    # Again as an unprivileged user, in a directory it owns (the temp dir is opened for
    # passing through only).
    ok
    chmod 711 "$tmp"
    mkdir "$tmp/unpriv" && chown 65534:65534 "$tmp/unpriv"
    drop=
    if setpriv --reuid=65534 --regid=65534 --clear-groups true 2>/dev/null; then
        drop="setpriv --reuid=65534 --regid=65534 --clear-groups"
    elif runuser -u nobody -- true 2>/dev/null; then
        drop="runuser -u nobody --"
    fi
    if [ -z "$drop" ]; then
        echo "$me: the unprivileged half is skipped: neither setpriv nor runuser can drop to uid 65534 here"
    elif ! $drop sh -c "cd '$tmp/unpriv' && test -w . && test -x '$gen' && test -r '$self'"; then
        echo "$me: the unprivileged half is skipped: uid 65534 cannot use $tmp/unpriv, the tools or $self"
    else
        $drop env SVO_BINARY_DIR="$SVO_BINARY_DIR" sh "$self" --fs-only "$tmp/unpriv/fs" ||
            fail "the unprivileged half failed (see above)"
        # test_atomic's cases as uid 65534 too, when it is built.
        if [ -x "$bindir/formats_atomic" ]; then
            mkdir "$tmp/unpriv/c" && chown 65534:65534 "$tmp/unpriv/c"
            $drop env TMPDIR="$tmp/unpriv/c" "$bindir/formats_atomic" ||
                fail "formats_atomic as uid 65534 failed"
        fi
    fi
fi

echo "$me: $checks checks, $fails failed"
if [ $fails -eq 0 ]; then rm -rf "$tmp"; exit 0; fi
exit 1
