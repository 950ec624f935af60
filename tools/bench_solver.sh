#!/bin/sh
# bench_solver.sh - our multicut solver against bioimage-cpp (PyPI) on generated instances.
# Generates gen_tracks instances (1e6 edges by default) for the given seeds into a work folder
# (never into the tree), then per instance runs, back to back and alternating R times:
#   ours:      mmm-segment --graph FILE --threads T (solve time as the program reports it)
#   reference: bioimage-cpp MulticutDecomposer(KernighanLinMulticut) = decomposed GAEC + KL on
#              T threads (tools/mc_ref_bioimage.py; only optimize() is timed)
# and prints a Markdown table: instance, |V|, |E|, largest positive component, objectives,
# median times, ratio ours / reference, and the load average seen before each pair.
# Figures only: nothing here passes or fails on time. The machine may be shared: read the
# load column, and compare times only within one run.
#
# Usage: tools/bench_solver.sh [--seeds "1 2 3 4 5 6 7 8"] [--edges N] [--reps R] [--threads T]
#                              [--work DIR] [--bin DIR] [--python PY] [--plain] [--setup]
#                              [--team] [--ours-args "ARGS"]
#   --seeds    gen_tracks seeds (default "1 2 3 4 5 6 7 8"; seed 1 = tracks_1e6)
#   --edges    target edges per instance (default 1000000)
#   --reps     alternations per instance, medians reported (default 3)
#   --threads  threads for ours and for the reference (default 2)
#   --work     folder for instances and the venv (default /tmp/bench_solver)
#   --bin      folder with mmm-segment (default build/bin of this tree)
#   --python   python with bioimage_cpp (default WORK/venv/bin/python)
#   --plain    also bioimage-cpp GAEC + KL without decomposition (1 thread; objective column)
#   --setup    create WORK/venv and pip-install bioimage-cpp and numpy first
#   --team     ours with --kl-team (a giant component's KL passes on all threads)
#   --ours-args extra mmm-segment options for ours, e.g. "--starts 1 --kl-singleton-patience 256
#              --kl-singleton-scale 0" (split on spaces; shown in the table's title)
set -eu
here=$(cd "$(dirname "$0")/.." && pwd)
seeds="1 2 3 4 5 6 7 8"
edges=1000000
reps=3
threads=2
work=/tmp/bench_solver
bin="$here/build/bin"
py=""
plain=0
setup=0
team=""
ours_args=""
while [ $# -gt 0 ]; do
  case "$1" in
    --seeds) seeds=$2; shift 2 ;;
    --edges) edges=$2; shift 2 ;;
    --reps) reps=$2; shift 2 ;;
    --threads) threads=$2; shift 2 ;;
    --work) work=$2; shift 2 ;;
    --bin) bin=$2; shift 2 ;;
    --python) py=$2; shift 2 ;;
    --plain) plain=1; shift ;;
    --setup) setup=1; shift ;;
    --team) team=--kl-team; shift ;;
    --ours-args) ours_args=$2; shift 2 ;;
    -h|--help) sed -n '2,27p' "$0"; exit 0 ;;
    *) echo "bench_solver.sh: error: unknown argument $1" >&2; exit 2 ;;
  esac
done
seg="$bin/mmm-segment"
gen_src="$here/../shared/multicut/gen_tracks.c"
ref="$here/tools/mc_ref_bioimage.py"
[ -x "$seg" ] || { echo "bench_solver.sh: error: $seg not found (build first)" >&2; exit 1; }
[ -e "$gen_src" ] || { echo "bench_solver.sh: error: $gen_src not found" >&2; exit 1; }
mkdir -p "$work"
[ -n "$py" ] || py="$work/venv/bin/python"
if [ "$setup" = 1 ] && [ ! -x "$work/venv/bin/python" ]; then
  echo "bench_solver.sh: creating $work/venv with bioimage-cpp" >&2
  python3 -m venv "$work/venv"
  "$work/venv/bin/pip" install -q bioimage-cpp numpy >&2
fi
"$py" -c "import bioimage_cpp" 2>/dev/null || {
  echo "bench_solver.sh: error: $py cannot import bioimage_cpp (run with --setup)" >&2; exit 1; }
[ -x "$work/gen_tracks" ] || cc -O2 -o "$work/gen_tracks" "$gen_src" -lm

load() { cut -d' ' -f1 /proc/loadavg; }
kv() { tr ' ' '\n' < "$1" | awk -F= -v k="$2" '$1==k {print $2; exit}'; }
median() { tr ' ' '\n' | awk 'NF' | sort -g | awk '{a[NR]=$1} END {if (NR==0) print "-"; else if (NR%2) print a[(NR+1)/2]; else printf "%.1f\n", (a[NR/2]+a[NR/2+1])/2}'; }
tmp=$(mktemp -d /tmp/bench_solver_run.XXXXXX)
trap 'rm -rf "$tmp"' EXIT INT TERM

echo "# bench_solver: ours = mmm-segment --graph --threads $threads${team:+ $team}${ours_args:+ $ours_args}; ref = bioimage-cpp $("$py" -c 'import importlib.metadata as m; print(m.version("bioimage-cpp"))') decomposed GAEC+KL, $threads threads"
echo "# $(nproc) cores, $reps alternations per instance (ours then ref), medians; load average at start: $(cut -d' ' -f1-3 /proc/loadavg)"
hdr="| instance | V | E | largest | objective ours | objective ref | ours - ref |"
sep="|---|---|---|---|---|---|---|"
[ "$plain" = 1 ] && { hdr="$hdr objective ref GAEC+KL |"; sep="$sep---|"; }
echo "$hdr ms ours | ms ref | ours / ref | load (1 min) per pair |"
echo "$sep---|---|---|---|"
for s in $seeds; do
  f="$work/s${s}_$edges.txt"
  if [ ! -e "$f" ]; then
    echo "bench_solver.sh: generating $f (gen_tracks $edges $s)" >&2
    "$work/gen_tracks" "$edges" "$s" "$work/s${s}_$edges" > "$tmp/gen.log" 2>&1 ||
      { cat "$tmp/gen.log" >&2; exit 1; }
  fi
  to=""; tr_=""; loads=""; oo=""; or_=""
  r=0
  while [ "$r" -lt "$reps" ]; do
    r=$((r + 1))
    loads="$loads $(load)"
    # shellcheck disable=SC2086 # ours_args is split on purpose
    "$seg" --graph "$f" --threads "$threads" $team $ours_args -q > "$tmp/ours" 2> "$tmp/ours.err" ||
      { cat "$tmp/ours.err" >&2; exit 1; }
    to="$to $(kv "$tmp/ours" time_ms)"
    oo=$(kv "$tmp/ours" objective)
    echo "bench_solver.sh: s$s rep $r ours $(kv "$tmp/ours" objective) $(kv "$tmp/ours" time_ms) ms" >&2
    "$py" "$ref" "$f" --threads "$threads" > "$tmp/ref" 2> "$tmp/ref.err" ||
      { cat "$tmp/ref.err" >&2; exit 1; }
    tr_="$tr_ $(kv "$tmp/ref" time_ms)"
    or_=$(kv "$tmp/ref" objective)
    echo "bench_solver.sh: s$s rep $r ref  $or_ $(kv "$tmp/ref" time_ms) ms" >&2
  done
  mo=$(echo "$to" | median)
  mr=$(echo "$tr_" | median)
  line="| s${s}_$edges | $(kv "$tmp/ours" n) | $(kv "$tmp/ours" m) | $(kv "$tmp/ours" largest_subproblem) | $oo | $or_ | $(awk -v a="$oo" -v b="$or_" 'BEGIN {printf "%.6f", a - b}') |"
  if [ "$plain" = 1 ]; then
    "$py" "$ref" "$f" --plain > "$tmp/plain" 2> "$tmp/plain.err" ||
      { cat "$tmp/plain.err" >&2; exit 1; }
    line="$line $(kv "$tmp/plain" objective) |"
  fi
  echo "$line $mo ($(echo $to | tr ' ' '/')) | $mr ($(echo $tr_ | tr ' ' '/')) | $(awk -v a="$mo" -v b="$mr" 'BEGIN {printf "%.2f", a / b}') | $(echo $loads | tr ' ' '/') |"
done
echo "# load average at end: $(cut -d' ' -f1-3 /proc/loadavg)"
