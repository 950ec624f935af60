#!/usr/bin/env bash
# bench_mapper.sh - mapper benchmarks (issue 4). Prints figures only; never pass/fail.
#   tools/bench_mapper.sh [--build DIR] [--frames N] [--rss-frames N] [--quick]
# Figures: per-stage ms and frames/s at 640x480 with up to 1500 tracks, without and with
# tiny YOLO (256 px), on synthetic frames and on gardens_point day_left (resized to 640x480);
# the same KLT work by bare OpenCV calls (overhead ratio, CPU time); peak RSS after 1000 and
# 10000 frames; gardens_point day_left / night_right at full size through mmm-mapper (live
# tracks, boxes, edges per frame), leaving /tmp/day_left_edges.lcmlog and
# /tmp/night_right_edges.lcmlog (yolo). Single OpenCV thread ("one core"), except the
# two-thread section: the mapper on 1 thread (OpenCV sequential) and on 2 (pipeline, OpenCV 2
# threads; also 1 thread with OpenCV 2, the old "two cores"), alternating in one run. The machine is
# shared: the load (uptime) is printed before and after, and CPU-time figures (cpu_ms_per_frame,
# fps_cpu) are given next to wall-clock ones.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build="$here/build"; frames=200; rss_frames=10000; quick=0
while [ $# -gt 0 ]; do
    case "$1" in
        --build) build=$2; shift ;;
        --frames) frames=$2; shift ;;
        --rss-frames) rss_frames=$2; shift ;;
        --quick) quick=1; frames=40; rss_frames=2000 ;;
        -h|--help) sed -n '2,11p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "usage: tools/bench_mapper.sh [--build DIR] [--frames N] [--rss-frames N] [--quick]" >&2; exit 2 ;;
    esac
    shift
done
bin="$build/bin"
for p in mmm-mapper mmm-bench-mapper; do
    [ -x "$bin/$p" ] || { echo "bench_mapper: error: $bin/$p not built (cmake --build $build)" >&2; exit 1; }
done
models="$here/models"
data="${MMM_DATA_DIR:-$here/../shared/data}"
tmp=$(mktemp -d /tmp/bench_mapper.XXXXXX)
trap 'rm -rf "$tmp"' EXIT

echo "# bench_mapper $(date -u +%FT%TZ) on $(nproc) cores; load before: $(uptime | sed 's/.*load average: //')"
echo "# frames=$frames rss_frames=$rss_frames; figures measured under the load shown"

# gardens_point day_left / night_right logs: /tmp from the importer helper, else import here.
gp_log() {
    local name=$1
    if [ -s "/tmp/$name.lcmlog" ]; then echo "/tmp/$name.lcmlog"; return; fi
    if [ -d "$data/gardens_point/$name" ] && [ -x "$bin/mmm-import" ]; then
        "$bin/mmm-import" folder --images "$data/gardens_point/$name" -o "$tmp/$name.lcmlog" -q >/dev/null
        echo "$tmp/$name.lcmlog"; return
    fi
    echo ""
}
day=$(gp_log day_left); night=$(gp_log night_right)

B="$bin/mmm-bench-mapper --threads 1 --width 640 --height 480 --reps 5"
T1500="--set klt_max_corners=1500"   # refill up to the 1500-track capacity at once
echo "## synthetic 640x480 (multi-scale texture, 2 px/frame), up to 1500 tracks"
$B --synthetic "$frames" $T1500 --bare --label synth_none
$B --synthetic "$frames" $T1500 --detector yolo --model "$models" --label synth_yolo
if [ -n "$day" ]; then
    echo "## gardens_point day_left resized to 640x480 (JPEG q90), up to 1500 tracks"
    $B --log "$day" --frames "$frames" $T1500 --bare --label day_left_none
    $B --log "$day" --frames "$frames" $T1500 --detector yolo --model "$models" --label day_left_yolo
    echo "## same, default KLT config (200 corners per refill)"
    $B --log "$day" --frames "$frames" --label day_left_none_default
else
    echo "## gardens_point: skipped (no /tmp/day_left.lcmlog and no $data/gardens_point + mmm-import)"
fi

echo "## two threads against one, tiny YOLO on every frame, 640x480, up to 1500 tracks (same run,"
echo "## alternating; modes threads:opencv_threads; fps = wall, cpu_ms_per_frame = all threads)"
C="$bin/mmm-bench-mapper --width 640 --height 480 --reps 3 --compare 1:1,2:2,1:2"
$C --synthetic "$frames" $T1500 --detector yolo --model "$models" --label synth_yolo_threads
if [ -n "$day" ]; then
    $C --log "$day" --frames "$frames" $T1500 --detector yolo --model "$models" --label day_left_yolo_threads
fi

echo "## peak RSS, synthetic raw gray 640x480, detector none, max_tracks 300 (frames made on the fly)"
$B --synthetic "$rss_frames" --raw --set max_tracks=300 --rss-at "1000,$rss_frames" --label rss

if [ -n "$day" ] && [ -n "$night" ] && [ "$quick" = 0 ]; then
    echo "## gardens_point full size through mmm-mapper (yolo, objectness >= 0.01, 256 px)"
    for name in day_left night_right; do
        log=$day; [ $name = night_right ] && log=$night
        "$bin/mmm-mapper" --lcm-url "file://$log?speed=0" --out-url "file://$tmp/${name}_edges.lcmlog?mode=w" \
            --detector yolo --model "$models" --threads 1 -q > "$tmp/$name.json"
        cp "$tmp/${name}_edges.lcmlog" "/tmp/${name}_edges.lcmlog.part" && mv "/tmp/${name}_edges.lcmlog.part" "/tmp/${name}_edges.lcmlog"
        python3 - "$name" "$tmp/$name.json" <<'PY'
import json, sys
d = json.load(open(sys.argv[2]))
print('{"label":"%s_full","frames":%d,"tracks_mean":%.1f,"boxes_per_frame":%.2f,"edges_per_frame":%.1f,"fps":%.2f,"ms":%s,"out":"/tmp/%s_edges.lcmlog"}'
      % (sys.argv[1], d["frames"], d["tracks_mean"], d["boxes_per_frame"], d["edges_per_frame"], d["fps"], json.dumps(d["ms"]), sys.argv[1]))
PY
    done
fi
echo "# load after: $(uptime | sed 's/.*load average: //')"
