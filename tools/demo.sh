#!/usr/bin/env bash
# mmm main job on the embedded default: sets up, builds, then runs the pipeline on a synthetic
# route (map season and query season): mmm-synth -> mmm-mapper -> mmm-segment -> mmm-eval.
#   tools/demo.sh [--frames N] [--query-season K] [--detector yolo|oracle] [--out DIR] [--no-setup]
# --detector: yolo (default: tiny YOLO boxes, models/yolov3-tiny) or oracle (alias lcm: the
#   synthetic world's exact BOXES_GT boxes). The boxes used are named on stderr and as the
#   first line on stdout ('# boxes: ...').
# Outputs go to out/demo/ (git-ignored); the Top-X table is printed on stdout.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
frames=1000; qseason=3; out="$here/out/demo"; setup=1; detector=yolo
usage() {
    echo "usage: tools/demo.sh [--frames N] [--query-season K] [--detector yolo|oracle] [--out DIR] [--no-setup]" >&2
    exit 2
}
while [ $# -gt 0 ]; do
    case "$1" in
        --frames|--query-season|--out|--detector) [ $# -ge 2 ] || usage ;;
    esac
    case "$1" in
        --frames) frames=$2; shift ;;
        --query-season) qseason=$2; shift ;;
        --out) out=$2; shift ;;
        --detector) detector=$2; shift ;;
        --no-setup) setup=0 ;;
        -h|--help) sed -n '2,8p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) usage ;;
    esac
    shift
done
case "$detector" in
    yolo) ;;
    oracle|lcm) detector=oracle ;;
    *) echo "tools/demo.sh: --detector must be yolo or oracle (alias lcm), not '$detector'" >&2; usage ;;
esac
say() { printf 'mmm-demo: %s\n' "$*" >&2; }
models="$here/models"
if [ "$detector" = yolo ]; then
    boxes="# boxes: tiny YOLO (models/yolov3-tiny)"
    dflags=(--detector yolo --model "$models")
else
    boxes="# boxes: BOXES_GT (oracle)"
    dflags=(--detector lcm --boxes-channel BOXES_GT)
fi
# set-up and build talk on stderr: stdout holds the '# boxes' line, then the table
[ "$setup" = 1 ] && bash "$here/tools/setup.sh" >&2
cmake -S "$here" -B "$here/build" -G Ninja >/dev/null
cmake --build "$here/build" -j "$(nproc 2>/dev/null || echo 2)" >&2
bin="$here/build/bin"
mkdir -p "$out"
need() { [ -x "$bin/$1" ] || { say "error: $bin/$1 was not built"; exit 1; }; }
need mmm-synth; need mmm-mapper; need mmm-segment; need mmm-eval
if [ "$detector" = yolo ] && [ ! -f "$models/yolov3-tiny.weights" ]; then
    say "error: $models/yolov3-tiny.weights missing (run tools/setup.sh, or --detector oracle)"
    exit 1
fi
say "${boxes#\# }"
printf '%s\n' "$boxes"

say "1/5 synthetic map run (season 0, $frames frames) and query run (season $qseason)"
# 2 m/s at 10 fps: 0.2 m a frame, so 1000 frames make a 200 m route; JPEG keeps logs small.
synth=(--frames "$frames" --seed 1 --speed-mps 2 --jpeg 90 -q)
"$bin/mmm-synth" "${synth[@]}" --season 0 -o "$out/map_run.lcmlog" > /dev/null
"$bin/mmm-synth" "${synth[@]}" --season "$qseason" -o "$out/query_run.lcmlog" > /dev/null
say "2/5 mmm-mapper on the map run (${boxes#\# boxes: })"
"$bin/mmm-mapper" --lcm-url "file://$out/map_run.lcmlog?speed=0" \
    --out-url "file://$out/edges.lcmlog?mode=w" "${dflags[@]}" -q > "$out/mapper.json"
say "3/5 mmm-segment: multicut -> minimal map segments"
"$bin/mmm-segment" --edges "$out/edges.lcmlog" --camera "$out/map_run.lcmlog" \
    -o "$out/map.mmmmap" --report "$out/report" --no-baselines -q > "$out/segment.json"
say "4/5 mmm-vocab: full-map BOW baseline vocabulary"
if [ -x "$bin/mmm-vocab" ]; then
    "$bin/mmm-vocab" --map "$out/map.mmmmap" --map-log "$out/map_run.lcmlog" -o "$out/map.vocab" -q > "$out/vocab.json"
    vflags=(--vocab "$out/map.vocab")
else vflags=(); fi
say "5/5 mmm-eval: Top-X table (map season 0 -> query season $qseason)"
# Distances sized for a 200 m route (the paper's 100 m / 10 m / 10 m fit km-long routes).
"$bin/mmm-eval" --map "$out/map.mmmmap" --map-log "$out/map_run.lcmlog" \
    --query-log "$out/query_run.lcmlog" "${vflags[@]}" --report "$out/eval" -q \
    --start-every-m 5 --run-length-m 20 --nms-m 5 --correct-m 5 --topx 1,2,5,10,20
say "done: outputs in $out (${boxes#\# })"
