#!/bin/sh
# bench_multicut.sh - multicut solver benchmark: every instance of ../shared/multicut (and, with
# --big, the 1e7-edge instance made by gen_tracks in /tmp) through `mmm-segment --graph`.
# Prints a Markdown table: objective (GAEC and GAEC+KLj), components, sub-problems, load ms,
# solve ms (wall), solve CPU ms (all threads; on a loaded machine solve CPU / threads is closer
# to the unloaded wall time than the wall time is), process CPU seconds (user+sys, load + solve + gzip; with /usr/bin/time -v), peak RSS
# (from /usr/bin/time -v when present, else the program's getrusage figure),
# and scores against the .vtx ground truth (mmm-mcscore). Figures only: never fails on time.
#
# Usage: tools/bench_multicut.sh [--bin DIR] [--data DIR] [--big] [--threads N] [--reps R]
#   --bin DIR    folder with mmm-segment and mmm-mcscore (default: build/bin of this tree)
#   --data DIR   instance folder (default: ../shared/multicut next to this tree)
#   --big        also the 1e7 instance (/tmp/tracks_1e7.txt; generated if missing, 264 MB)
#   --reps R     run each instance R times, report the fastest solve (default 1)
set -eu
here=$(cd "$(dirname "$0")/.." && pwd)
bin="$here/build/bin"
data="$here/../shared/multicut"
big=0
threads=2
reps=1
while [ $# -gt 0 ]; do
  case "$1" in
    --bin) bin=$2; shift 2 ;;
    --data) data=$2; shift 2 ;;
    --big) big=1; shift ;;
    --threads) threads=$2; shift 2 ;;
    --reps) reps=$2; shift 2 ;;
    -h|--help) sed -n '2,13p' "$0"; exit 0 ;;
    *) echo "bench_multicut.sh: error: unknown argument $1" >&2; exit 2 ;;
  esac
done
seg="$bin/mmm-segment"
score="$bin/mmm-mcscore"
[ -x "$seg" ] || { echo "bench_multicut.sh: error: $seg not found (build first)" >&2; exit 1; }
tmp=$(mktemp -d /tmp/bench_multicut.XXXXXX)
trap 'rm -rf "$tmp"' EXIT INT TERM

instances=""
for f in "$data"/tracks_*.txt.gz; do
  [ -e "$f" ] && instances="$instances $f"
done
if [ "$big" = 1 ]; then
  if [ ! -e /tmp/tracks_1e7.txt ]; then
    echo "bench_multicut.sh: generating /tmp/tracks_1e7.txt (gen_tracks 10000000 1)" >&2
    cc -O2 -o "$tmp/gen_tracks" "$data/gen_tracks.c" -lm
    "$tmp/gen_tracks" 10000000 1 /tmp/tracks_1e7 >&2
  fi
  instances="$instances /tmp/tracks_1e7.txt"
fi

have_time=0
[ -x /usr/bin/time ] && have_time=1
echo "# mmm-segment --graph, threads=$threads, $(nproc) cores, load: $(cut -d' ' -f1-3 /proc/loadavg)"
echo "| instance | n | m | sub-problems | GAEC objective | GAEC+KLj objective | components | load ms | solve ms | solve CPU ms | process CPU s | peak RSS MiB | ARI traj | ARI box | box purity | box frag |"
echo "|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|---|"
for f in $instances; do
  name=$(basename "$f" | sed 's/\.txt.*//')
  best=""
  r=0
  while [ $r -lt "$reps" ]; do
    r=$((r + 1))
    if [ $have_time = 1 ]; then
      /usr/bin/time -v "$seg" --graph "$f" --threads "$threads" -q --labels "$tmp/labels" \
        > "$tmp/out" 2> "$tmp/err" || { cat "$tmp/err" >&2; continue; }
      rss=$(awk -F: '/Maximum resident set size/ {printf "%.1f", $2/1024}' "$tmp/err")
      cpu=$(awk -F: '/User time/ {u=$2} /System time/ {s=$2} END {printf "%.1f", u+s}' "$tmp/err")
    else
      "$seg" --graph "$f" --threads "$threads" -q --labels "$tmp/labels" > "$tmp/out"
      rss=$(tr ' ' '\n' < "$tmp/out" | awk -F= '$1=="peak_rss_mib" {print $2}')
      cpu="-"
    fi
    kv() { tr ' ' '\n' < "$tmp/out" | awk -F= -v k="$1" '$1==k {print $2}'; }
    t=$(kv time_ms)
    if [ -z "$best" ] || awk -v a="$t" -v b="$best" 'BEGIN {exit !(a < b)}'; then
      best=$t
      line="| $name | $(kv n) | $(kv m) | $(kv subproblems) | $(kv objective_gaec) | $(kv objective) | $(kv components) | $(kv load_ms) | $t | $(kv solve_cpu_ms) | $cpu | $rss"
      vtx=$(echo "$f" | sed 's/\.txt/.vtx/')
      sc=""
      if [ -x "$score" ] && [ -e "$vtx" ]; then
        sc=$("$score" --labels "$tmp/labels" --vtx "$vtx")
      fi
      skv() { echo "$sc" | tr ' ' '\n' | awk -F= -v k="$1" '$1==k {print $2}'; }
      if [ -n "$sc" ]; then
        line="$line | $(skv ari_traj) | $(skv ari_box) | $(skv purity_box) | $(skv frag_box) |"
      else
        line="$line | - | - | - | - |"
      fi
    fi
  done
  echo "$line"
done
