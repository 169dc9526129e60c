#!/bin/sh
# tools/batch-slurm.sh - a batch manifest as a Slurm job array: array task N builds the
# asset on manifest line N with the same stage commands as tools/batch.mk (both run
# tools/batch-asset.sh), so the outputs are the same bytes; a second job, after the whole
# array, writes OUT/summary.csv and OUT/summary.json.
#
#   tools/batch-slurm.sh submit MANIFEST [OUT] [-- SBATCH-OPTIONS...]
#       submits both jobs and prints their ids; with --wait among the options, returns
#       when the summary is written: 0 when every asset is ok, else 1.
# By hand (what submit does; M and OUT on a file system every node sees):
#   sbatch --array=$(tools/batch-asset.sh array M) tools/batch-slurm.sh M OUT
#   sbatch --dependency=afterany:JOBID tools/batch-slurm.sh --summary M OUT
#
# OUT defaults to batch-out/<manifest name>, as in batch.mk. Environment (exported to the
# jobs): SVO_BIN (the tools' folder; default $SVO_BUILD_DIR/bin or build/bin beside this
# script), SVO_VIEW, SVO_THUMBNAILS, SVO_THREADS (default: the task's
# SLURM_CPUS_PER_TASK) as in tools/batch-asset.sh. A task's log is
# OUT/.batch/slurm-JOB_TASK.out under submit, else sbatch's default.
# Line numbers are array indices: Slurm refuses indices >= MaxArraySize (default 1001).
#SBATCH --job-name=svo-batch
#SBATCH --cpus-per-task=1
set -u

die() { echo "batch-slurm: $*" >&2; exit 2; }

# This script's folder. Under sbatch it runs from a copy in the spool folder: then the
# folder submit exported, or the job's command path, or tools/ in the submit folder.
tools_dir() {
    for d in "${SVO_BATCH_TOOLS:-}" "$(cd "$(dirname "$0")" 2>/dev/null && pwd)"; do
        [ -n "$d" ] && [ -f "$d/batch-asset.sh" ] && { echo "$d"; return 0; }
    done
    if [ -n "${SLURM_JOB_ID:-}" ]; then
        c=$(scontrol show job "$SLURM_JOB_ID" 2>/dev/null | sed -n 's/^ *Command=\([^ ]*\).*/\1/p' | head -n 1)
        [ -n "$c" ] && [ -f "$(dirname "$c")/batch-asset.sh" ] && { (cd "$(dirname "$c")" && pwd); return 0; }
        [ -f "${SLURM_SUBMIT_DIR:-.}/tools/batch-asset.sh" ] && { echo "${SLURM_SUBMIT_DIR}/tools"; return 0; }
    fi
    die "cannot find batch-asset.sh (set SVO_BATCH_TOOLS to the project's tools/ folder)"
}
tools=$(tools_dir) || exit 2
asset() { sh "$tools/batch-asset.sh" "$@"; }
abspath() { case $1 in /*) echo "$1" ;; *) echo "$PWD/$1" ;; esac; }

case ${1:-} in
submit)
    shift
    [ $# -ge 1 ] && [ "$1" != -- ] || die "usage: batch-slurm.sh submit MANIFEST [OUT] [-- SBATCH-OPTIONS...]"
    manifest=$(abspath "$1"); shift
    m=$(basename "$manifest"); out=$(abspath "batch-out/${m%.*}")
    if [ $# -gt 0 ] && [ "$1" != -- ]; then out=$(abspath "$1"); shift; fi
    if [ $# -gt 0 ]; then [ "$1" = -- ] || die "unexpected '$1' (sbatch options go after --)"; shift; fi
    case "$manifest$out" in *[[:space:]]*) die "no spaces in MANIFEST or OUT" ;; esac
    command -v sbatch >/dev/null || die "sbatch not found (Slurm's client commands)"
    # The tools' folder as the jobs will see it (the same path on every node).
    root=$(cd "$tools/.." && pwd)
    SVO_BIN=$(abspath "${SVO_BIN:-${SVO_BUILD_DIR:-$root/build}/bin}")
    [ -x "$SVO_BIN/svo-gen" ] && [ -x "$SVO_BIN/svo-pack" ] ||
        die "$SVO_BIN/svo-gen or svo-pack not found (build the tools with tools/dev build, or set SVO_BIN)"
    SVO_BATCH_TOOLS=$tools
    export SVO_BIN SVO_BATCH_TOOLS
    spec=$(asset array "$manifest") || exit 2
    mkdir -p "$out/.batch" || exit 1
    # --wait goes to the summary job only: the array is submitted without waiting.
    wait="" keep=""
    for o in "$@"; do
        if [ "$o" = --wait ] || [ "$o" = -W ]; then wait=--wait; else keep="$keep $o"; fi
    done
    # shellcheck disable=SC2086  # sbatch options are words
    job=$(sbatch --parsable --array="$spec" --output="$out/.batch/slurm-%A_%a.out" $keep \
        "$tools/batch-slurm.sh" "$manifest" "$out") || die "sbatch refused the array"
    job=${job%%;*}
    echo "batch-slurm: array job $job: manifest lines $spec of $manifest into $out" >&2
    # shellcheck disable=SC2086
    sum=$(sbatch --parsable --dependency=afterany:"$job" --output="$out/.batch/slurm-%j-summary.out" \
        $keep $wait "$tools/batch-slurm.sh" --summary "$manifest" "$out")
    rc=$?
    sum=${sum%%;*}
    echo "batch-slurm: summary job $sum (after $job): $out/summary.csv" >&2
    echo "$job $sum"
    [ -z "$wait" ] || [ -f "$out/summary.csv" ] || {
        echo "batch-slurm: no summary written (see $out/.batch/slurm-*.out)" >&2; exit 1; }
    exit $rc
    ;;
--summary)
    [ $# -eq 3 ] || die "usage: batch-slurm.sh --summary MANIFEST OUT"
    asset summary "$2" "$3" || exit $?
    # Non-zero when an asset is not ok, so that sbatch --wait reports it.
    awk -F, 'NR > 1 && $2 != "ok" { bad = 1 } END { exit bad }' "$3/summary.csv"
    ;;
-h | --help | "")
    sed -n '2,20p' "$0" | sed 's/^# \{0,1\}//'
    [ $# -gt 0 ] || exit 2
    ;;
*)
    [ $# -eq 2 ] || die "usage: sbatch --array=LINES batch-slurm.sh MANIFEST OUT (or: batch-slurm.sh submit ...)"
    [ -n "${SLURM_ARRAY_TASK_ID:-}" ] || die "not a Slurm array task (no SLURM_ARRAY_TASK_ID): use sbatch --array=... or submit"
    [ -n "${SVO_THREADS:-}" ] || [ -z "${SLURM_CPUS_PER_TASK:-}" ] || SVO_THREADS=$SLURM_CPUS_PER_TASK
    export SVO_THREADS="${SVO_THREADS:-}"
    echo "batch-slurm: task $SLURM_ARRAY_TASK_ID of job ${SLURM_ARRAY_JOB_ID:-?} on $(hostname)" >&2
    asset build "$1" "$SLURM_ARRAY_TASK_ID" "$2"
    ;;
esac
