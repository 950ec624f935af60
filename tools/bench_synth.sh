#!/usr/bin/env bash
# Benchmark of mmm-synth: frames/s at 640x480 on one core and peak RSS of a short and a long
# run. Prints figures only (never pass/fail on time).
#   tools/bench_synth.sh [BUILD_DIR] [LONG_FRAMES]
# BUILD_DIR defaults to build/; LONG_FRAMES to 10000. The long run writes MJPEG (quality 90)
# so the log stays small (~1 GB); a raw BGR run of 1000 frames is timed too. wall_fps is what
# a user waits for; cpu_fps = frames / (user + sys CPU time) is the one-core figure that does
# not depend on how loaded the (shared) machine is.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
bdir=${1:-$here/build}
long=${2:-10000}
bin=$bdir/bin/mmm-synth
[ -x "$bin" ] || { echo "bench_synth: error: $bin not built" >&2; exit 1; }
tmp=$(mktemp -d /tmp/bench_synth.XXXXXX)
trap 'rm -rf "$tmp"' EXIT
pin=""
command -v taskset >/dev/null 2>&1 && pin="taskset -c 0"
echo "machine: $(nproc) cores; load before: $(uptime | sed 's/.*load average: //')"
echo "pinning: ${pin:-none} (OpenCV threads share that one core)"

run() { # name frames args...
    local name=$1 frames=$2; shift 2
    local t0 t1
    t0=$(date +%s.%N)
    /usr/bin/time -v -o "$tmp/$name.time" $pin "$bin" -q --frames "$frames" --seed 1 -o "$tmp/$name.lcmlog" "$@"
    t1=$(date +%s.%N)
    local rss size cpu
    rss=$(awk -F: '/Maximum resident set size/ {gsub(/ /,"",$2); print $2}' "$tmp/$name.time")
    cpu=$(awk -F: '/User time|System time/ {c += $2} END {print c}' "$tmp/$name.time")
    size=$(stat -c %s "$tmp/$name.lcmlog")
    awk -v n="$name" -v f="$frames" -v a="$t0" -v b="$t1" -v r="$rss" -v s="$size" -v c="$cpu" \
        'BEGIN { printf "%-10s frames=%-6d wall_s=%7.2f wall_fps=%6.1f cpu_s=%7.2f cpu_fps=%6.1f peak_rss_kb=%-7d log_mb=%.1f\n", n, f, b-a, f/(b-a), c, f/c, r, s/1048576 }'
    rm -f "$tmp/$name.lcmlog"
}

run raw_1000 1000
run jpeg_100 100 --jpeg 90
run jpeg_long "$long" --jpeg 90
for k in 1 2 3; do run "jpeg_s$k" 1000 --jpeg 90 --season "$k"; done
a=$(awk -F: '/Maximum resident set size/ {gsub(/ /,"",$2); print $2}' "$tmp/jpeg_100.time")
b=$(awk -F: '/Maximum resident set size/ {gsub(/ /,"",$2); print $2}' "$tmp/jpeg_long.time")
awk -v a="$a" -v b="$b" -v n="$long" 'BEGIN { printf "peak RSS: 100 frames %d kB, %d frames %d kB, ratio %.3f\n", a, n, b, b/a }'
echo "load after: $(uptime | sed 's/.*load average: //')"
