#!/bin/sh
# test_sdk.sh - the installed SDK (issue 14): cmake --install into a staging folder
# (DESTDIR), then examples/sdk/optical_depth.c built against it with pkg-config and with
# find_package(svo), run on a .svo that the installed svo-pack made from a .svol written by
# the tests' own encoder (sdk_fixture), and compared with the exact optical depth.
set -u
bin="$SVO_BINARY_DIR/bin"
src="$SVO_SOURCE_DIR"
flags="${SVO_SDK_FLAGS:-}"   # the sanitizers, when the build has them
fails=0
ok() { echo "ok   $*"; }
bad() { echo "FAIL $*"; fails=$((fails + 1)); }
check() { d=$1; shift; if "$@"; then ok "$d"; else bad "$d"; fi; }
tmp=$(mktemp -d)
trap 'rm -rf "$tmp"' EXIT
prefix=/opt/svo-sdk-test
stage="$tmp/stage"
root="$stage$prefix"

if ! DESTDIR="$stage" cmake --install "$SVO_BINARY_DIR" --prefix "$prefix" >"$tmp/install.log" 2>&1; then
    cat "$tmp/install.log"
    echo "FAIL cmake --install into DESTDIR"
    exit 1
fi
check "nothing installed outside DESTDIR" [ ! -e "$prefix" ]
libdir=$(dirname "$(find "$root" -name svo.pc)")/..
for f in bin/svo-gen bin/svo-pack bin/svo-info include/svo/svo_packed.h include/svo/svo_volume.h \
         include/svo/svo_build.h include/svo/svo_gen.h include/svo/svo_traverse.h \
         include/svo/svo_shared.h share/svo/shaders/svo_traverse.h; do
    check "installed $f" [ -f "$root/$f" ]
done
check "installed libsvo.a" [ -f "$libdir/libsvo.a" ]
check "installed the CMake package" [ -f "$libdir/cmake/svo/svoConfig.cmake" ]
if [ -x "$bin/svo-view" ]; then
    for f in bin/svo-view bin/svo-accuracy share/svo/shaders/svo_view.comp; do
        check "installed $f" [ -f "$root/$f" ]
    done
fi
# Internal headers stay in the source tree.
for h in svo_io.h svo_vdb_internal.h svo_vdb_fd.h svo_reference.h tool_util.h volume_io.h; do
    check "internal $h not installed" [ -z "$(find "$root" -name "$h")" ]
done
# Every installed header compiles alone, as C (what a consumer includes first).
for h in "$root"/include/svo/*.h; do
    name=$(basename "$h")
    case "$name" in svo_vdb.h) continue ;; esac
    printf '#include <svo/%s>\nint main(void) { return 0; }\n' "$name" >"$tmp/h.c"
    check "include <svo/$name> compiles alone" cc -std=c11 -Wall -Wextra -Werror -fsyntax-only -I"$root/include" "$tmp/h.c"
done

"$bin/sdk_fixture" "$tmp/col.svol" >"$tmp/expected" || bad "sdk_fixture"
"$root/bin/svo-pack" -q "$tmp/col.svol" -o "$tmp/col.svo" || bad "the installed svo-pack"

export PKG_CONFIG_PATH="$libdir/pkgconfig"
check "pkg-config: build the example" \
    sh -c 'cc -std=c11 -Wall -Wextra -Werror -O2 $3 "$1" $(pkg-config --cflags --libs svo) -o "$2"' _ \
    "$src/examples/sdk/optical_depth.c" "$tmp/od_pc" "$flags"
check "find_package(svo): configure and build the example" \
    sh -c 'cmake -S "$1" -B "$2" -DCMAKE_PREFIX_PATH="$3" -DCMAKE_C_FLAGS="-Wall -Werror $4" \
             -DCMAKE_EXE_LINKER_FLAGS="$4" >"$2.log" 2>&1 &&
           cmake --build "$2" >>"$2.log" 2>&1 || { cat "$2.log"; exit 1; }' _ \
    "$src/examples/sdk" "$tmp/od_cmake" "$root" "$flags"

# Each build's tau against the exact one (float traversal: relative 1e-6).
for exe in "$tmp/od_pc" "$tmp/od_cmake/optical_depth"; do
    [ -x "$exe" ] || continue
    while read -r x y tau; do
        got=$("$exe" "$tmp/col.svo" "$x" "$y" | awk '{print $2}')
        check "$(basename "$exe") ray at ($x, $y): tau $got, exact $tau" \
            awk -v g="$got" -v e="$tau" 'BEGIN { d = g - e; if (d < 0) d = -d; exit !(g != "" && d <= 1e-6 * (e > 1 ? e : 1)) }'
    done <"$tmp/expected"
done
check "the example refuses a missing file with exit 1" \
    sh -c '"$1" "$2/none.svo" 2>/dev/null; [ $? -eq 1 ]' _ "$tmp/od_pc" "$tmp"

# The OpenVDB bridge's library, when it was built: both link lines give a working program.
if [ -f "$libdir/libsvo_vdb.a" ]; then
    printf '#include <stdio.h>\n#include <svo/svo_vdb.h>\nint main(void) { puts(svo_vdb_library_version()); return 0; }\n' >"$tmp/v.c"
    check "pkg-config svo-vdb: link and run" \
        sh -c 'cc -std=c11 $3 "$1" $(pkg-config --cflags --libs svo-vdb) -o "$2" && "$2" | grep -q "^[0-9]"' _ "$tmp/v.c" "$tmp/v_pc" "$flags"
    mkdir -p "$tmp/vcm"
    cp "$tmp/v.c" "$tmp/vcm/v.c"
    printf 'cmake_minimum_required(VERSION 3.16)\nproject(v C CXX)\nfind_package(svo REQUIRED COMPONENTS svo_vdb)\nadd_executable(v v.c)\ntarget_link_libraries(v PRIVATE svo::svo_vdb)\n' >"$tmp/vcm/CMakeLists.txt"
    check "find_package(svo COMPONENTS svo_vdb): link and run" \
        sh -c 'cmake -S "$1" -B "$1/b" -DCMAKE_PREFIX_PATH="$2" -DCMAKE_C_FLAGS="$3" -DCMAKE_EXE_LINKER_FLAGS="$3" \
                 >"$1.log" 2>&1 && cmake --build "$1/b" >>"$1.log" 2>&1 &&
               "$1/b/v" | grep -q "^[0-9]" || { cat "$1.log"; exit 1; }' _ "$tmp/vcm" "$root" "$flags"
fi

[ $fails -eq 0 ] || { echo "$fails failed"; exit 1; }
echo "all passed"
