#!/usr/bin/env bash
# The README's real-data table: gardens_point day_left (map) -> night_right (query), end to end:
# mmm-import -> mmm-mapper (tiny YOLO) -> mmm-segment (dense patch-normalised ORB) ->
# mmm-cnnproto -> mmm-eval with the five classifiers. Needs a build (cmake + ninja) and the
# model (tools/setup.sh).
#   tools/gardens.sh [--data DIR] [--out DIR] [--start-every-m M] [--fast]
# --data: the folder holding gardens_point/ ($MMM_DATA_DIR, else ../shared/data).
# --fast: the default FAST-corner front end instead of --orb-pre patchnorm --orb-grid 200.
# Outputs go to out/gardens/ (git-ignored); the Top-X table is printed on stdout.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
data=${MMM_DATA_DIR:-$here/../shared/data}; out="$here/out/gardens"; every=10
front=(--orb-pre patchnorm --orb-grid 200)
while [ $# -gt 0 ]; do
    case "$1" in
        --data) data=$2; shift ;;
        --out) out=$2; shift ;;
        --start-every-m) every=$2; shift ;;
        --fast) front=(--orb-pre none --orb-grid 0) ;;
        -h|--help) sed -n '2,9p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "usage: tools/gardens.sh [--data DIR] [--out DIR] [--start-every-m M] [--fast]" >&2
           exit 2 ;;
    esac
    shift
done
say() { printf 'mmm-gardens: %s\n' "$*" >&2; }
bin="$here/build/bin"; models="$here/models"
gp="$data/gardens_point"
[ -d "$gp/day_left" ] && [ -d "$gp/night_right" ] ||
    { say "error: $gp/day_left and night_right not found (--data DIR or MMM_DATA_DIR)"; exit 1; }
for p in mmm-import mmm-mapper mmm-segment mmm-cnnproto mmm-eval; do
    [ -x "$bin/$p" ] || { say "error: $bin/$p was not built (cmake -S . -B build -G Ninja && ninja -C build)"; exit 1; }
done
[ -f "$models/yolov3-tiny.weights" ] || { say "error: $models/yolov3-tiny.weights missing (tools/setup.sh)"; exit 1; }
mkdir -p "$out"
for run in day_left night_right; do
    say "import and map $run"
    "$bin/mmm-import" folder --images "$gp/$run" --spacing-m 1 -o "$out/$run.lcmlog" -q
done
say "mmm-mapper on day_left (tiny YOLO)"
"$bin/mmm-mapper" --lcm-url "file://$out/day_left.lcmlog?speed=0" \
    --out-url "file://$out/day_left_edges.lcmlog?mode=w" --detector yolo --model "$models" -q \
    > "$out/mapper.json"
say "mmm-segment ${front[*]}"
"$bin/mmm-segment" --edges "$out/day_left_edges.lcmlog" --camera "$out/day_left.lcmlog" \
    -o "$out/day_left.mmmmap" --report "$out/segments" "${front[@]}" -q > "$out/segment.json"
say "mmm-cnnproto (class prototypes for mmm-cnn)"
"$bin/mmm-cnnproto" --map "$out/day_left.mmmmap" --map-log "$out/day_left.lcmlog" \
    -o "$out/day_left_cnn.mmmmap" --cnn "model=$models" -q > "$out/cnnproto.json"
say "mmm-eval: day_left -> night_right"
"$bin/mmm-eval" --map "$out/day_left_cnn.mmmmap" --map-log "$out/day_left.lcmlog" \
    --query-log "$out/night_right.lcmlog" --vpc bow,mmm-bow,index,cnn,mmm-cnn \
    --cnn "model=$models,crops=2" --report "$out/eval" -q \
    --start-every-m "$every" --run-length-m 10 --nms-m 2 --correct-m 2 --topx 1,2,5,10,20
say "done: outputs in $out"
