#!/usr/bin/env bash
# Ablation rows of the issue-14 candidates, each against the paper's method on the same map and
# runs, with tiny YOLO boxes. Pairs (map -> query):
#   gardens_point day_left -> night_right and night_right -> day_left (1 m a frame;
#     --start-every-m 2 --run-length-m 10 --nms-m 2 --correct-m 2 --topx 1,2,5,10,20);
#   synthetic 200 m routes (1000 frames, 0.2 m a frame) of world seeds 1 and 2, season 0 ->
#     season 3 (night) and season 0 -> season 1 (overcast), with the demo's flags
#     (--start-every-m 5 --run-length-m 20 --nms-m 5 --correct-m 5 --topx 1,2,5,10,20).
# Rows (flags fixed here, before any outcome was seen on these pairs):
#   MMM-BOW / MMM-index: paper (defaults); bg (bg_frames 100, bg_k 0); geo (geo_box_scale 1.5);
#     spread (mmm-segment --spread-frames = 10 m of map images); none (mmm-segment --bg-desc
#     4096: background descriptors as a "none of the classes" outcome); nonek (the none map
#     plus none_k 5: a frame's class evidence weighted by its votes V as V / (V + 5)); star
#     (bench_vpr.sh's MMM-BOW*: bg_frames 100, bg_k 0, vote_margin 1); box2 / box4 (session 14:
#     mmm-segment orb_box_scale 2 / 4, the class ORB appearance from the box grown 2 / 4 times
#     about its centre, the same classes; 2 and 4 fixed before any outcome was seen); box4s
#     (box4 with star's settings: bench_vpr.sh's MMM-BOW*s);
#   MMM-CNN (mmm-cnnproto): paper (protos=1,context=0,grid=2: the class mean); tagged
#     (protos=0); context (context=1); ctxg1 (context=1,protos=0,grid=1, mmm-cnnproto's default
#     since this ablation); multi (ctxg1 with mmm-cnn crops=5: the live image at three scales);
#     grow (multi with each prototype pooled over its class box grown 4 times about its centre,
#     grow=4: the class with its surroundings; 4 was picked on the Gardens pairs, the
#     synthetic worlds are the check); bgp (grow's prototypes plus bgprotos=32 background
#     prototypes, whole map images away from every class: mmm-cnn's "none of the classes"
#     outcome, none=1; 32 fixed before any outcome was seen); bgps (the bgp map with mmm-cnn
#     none=2, the soft "none": the class share 1 / (1 + exp((b - best) / temp)), the rest flat;
#     a row since a Gardens-only look, the synthetic worlds are the check); ctr (the bgp map
#     with mmm-cnn center=100: every descriptor centred on its traversal's mean, the map's
#     prototypes on theirs and the live crops on a running mean of the live frames; W = 50 / 100 /
#     200 tried on the Gardens pairs, 100 kept and then run on the synthetic worlds; the 2 km
#     route of tools/bench_vpr.sh is the check); ctrs (ctr with none=2); ctrg (session 11: the
#     bgp prototypes pooled on a 2 x 2 grid, grid=2, 2048 dimensions, stored as int8 rows, q8=1,
#     so the map keeps bgp's bytes; mmm-cnn crops=5,center=100 as ctr).
#   tools/bench_ablation.sh [--out DIR] [--bin DIR] [--data DIR] [--only gardens|synth]
#                           [--seeds "1 2"] [--seasons "3 1"] [--reuse] [--rows LIST]
#   --rows LIST: only these rows (comma-separated names as above, plus base for the BOW and
#   CNN baselines, cnnpaper for the MMM-CNN paper row; default all)
# Prints one table per pair (Top-X accuracy % [95 % Wilson interval], n runs, model bytes, CPU ms
# a query) and writes OUT/ablation.csv.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
prog=bench_ablation
out="$here/out/bench_ablation"; bin="$here/build/bin"; data=${MMM_DATA_DIR:-$here/../shared/data}
only=all; reuse=0; rows_only=all; models="$here/models"; seeds="1 2"; seasons="3 1"
usage() { echo "usage: tools/bench_ablation.sh [--out DIR] [--bin DIR] [--data DIR] [--only gardens|synth] [--seeds LIST] [--seasons LIST] [--reuse]" >&2; exit 2; }
while [ $# -gt 0 ]; do
    case "$1" in
        --out) out=$2; shift ;;
        --bin) bin=$2; shift ;;
        --data) data=$2; shift ;;
        --only) only=$2; shift ;;
        --seeds) seeds=$2; shift ;;
        --seasons) seasons=$2; shift ;;
        --reuse) reuse=1 ;;
        --rows) rows_only=",$2," ; shift ;;
        -h|--help) awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0"; exit 0 ;;
        *) usage ;;
    esac
    shift
done
say() { printf '%s: %s\n' "$prog" "$*" >&2; }
# want ROW: 1 when ROW is selected by --rows
want() { [ "$rows_only" = all ] || [[ "$rows_only" == *",$1,"* ]]; }
# (--rows names the CNN paper row cnnpaper: paper alone selects the MMM-BOW / index one)
die() { printf '%s: error: %s\n' "$prog" "$*" >&2; exit 1; }
for p in mmm-import mmm-synth mmm-mapper mmm-segment mmm-vocab mmm-cnnproto mmm-eval; do
    [ -x "$bin/$p" ] || die "$bin/$p was not built (cmake -S . -B build -G Ninja && ninja -C build)"
done
[ -f "$models/yolov3-tiny.weights" ] || die "$models/yolov3-tiny.weights missing (tools/setup.sh)"
mkdir -p "$out"
say "load: $(uptime)"
# step NAME OUTPUT CMD...: run unless --reuse and OUTPUT exists; the log is OUTPUT.log
step() {
    local name=$1 outp=$2; shift 2
    if [ "$reuse" = 1 ] && [ -s "$outp" ]; then return 0; fi
    local t0=$SECONDS
    mkdir -p "$(dirname "$outp")"
    if ! "$@" > "$outp.log" 2>&1; then
        tail -5 "$outp.log" >&2; die "step '$name' failed (log $outp.log)"
    fi
    say "$name: $((SECONDS - t0)) s"
}
# make_map DIR MAPLOG SEGFLAGS...: mapper (tiny YOLO), segment (paper and spread), vocab and
# the four prototype variants
make_map() {
    local d=$1 log=$2 spread=$3; shift 3
    mkdir -p "$d"
    step "mapper $d" "$d/edges.lcmlog" "$bin/mmm-mapper" --lcm-url "file://$log?speed=0" \
        --out-url "file://$d/edges.lcmlog?mode=w" --detector yolo --model "$models" -q
    step "segment $d" "$d/map.mmmmap" "$bin/mmm-segment" --edges "$d/edges.lcmlog" --camera "$log" \
        -o "$d/map.mmmmap" --no-baselines -q "$@"
    want spread && step "segment spread $d" "$d/spread.mmmmap" "$bin/mmm-segment" --edges "$d/edges.lcmlog" \
        --camera "$log" -o "$d/spread.mmmmap" --no-baselines -q --spread-frames "$spread" "$@"
    local b
    for b in 2 4; do
        { want "box$b" || { [ "$b" = 4 ] && want box4s; }; } || continue
        printf 'orb_box_scale = %s\n' "$b" > "$d/box$b.conf"
        step "segment box$b $d" "$d/box$b.mmmmap" "$bin/mmm-segment" --edges "$d/edges.lcmlog" \
            --camera "$log" -o "$d/box$b.mmmmap" --no-baselines -q --config "$d/box$b.conf" "$@"
    done
    { want none || want nonek; } && step "segment none $d" "$d/none.mmmmap" "$bin/mmm-segment" --edges "$d/edges.lcmlog" \
        --camera "$log" -o "$d/none.mmmmap" --no-baselines -q --bg-desc 4096 "$@"
    step "vocab $d" "$d/map.vocab" "$bin/mmm-vocab" --map "$d/map.mmmmap" --map-log "$log" \
        -o "$d/map.vocab" -q
    local v
    for v in "paper:,protos=1,context=0,grid=2" "tagged:,protos=0,context=0,grid=2" \
             "context:,protos=1,context=1,grid=2" "ctxg1:,context=1,protos=0,grid=1" \
             "grow:,context=1,protos=0,grid=1,grow=4" \
             "bgp:,context=1,protos=0,grid=1,grow=4,bgprotos=32" \
             "bgpg:,context=1,protos=0,grid=2,grow=4,bgprotos=32,q8=1"; do
        # the paper's prototypes carry the baselines' map (base); ctxg1 also serves multi
        case "${v%%:*}" in
            paper) want paper || want base || continue ;;
            ctxg1) want ctxg1 || want multi || continue ;;
            bgp) want bgp || want bgps || want ctr || want ctrs || continue ;;
            bgpg) want ctrg || continue ;;
            *) want "${v%%:*}" || continue ;;
        esac
        step "cnnproto ${v%%:*} $d" "$d/cnn_${v%%:*}.mmmmap" "$bin/mmm-cnnproto" --map "$d/map.mmmmap" \
            --map-log "$log" -o "$d/cnn_${v%%:*}.mmmmap" --cnn "model=$models${v#*:}" -q
    done
}
# pair NAME MAPDIR MAPLOG QUERYLOG EVALFLAGS...
csv="$out/ablation.csv"
echo "pair,row,method,n,x,accuracy,ci_lo,ci_hi,model_bytes,cpu_ms" > "$csv"
pair() {
    local name=$1 d=$2 mlog=$3 qlog=$4; shift 4
    local e="$out/eval_$name"; mkdir -p "$e"
    local cfg="$e/cfg"; mkdir -p "$cfg"
    # every row at the paper's D_o = 1 m (mmm-eval follows the map's spacing otherwise)
    printf 'hyp_spacing_m = 1\n' > "$cfg/paper.conf"
    printf 'hyp_spacing_m = 1\nbg_frames = 100\nbg_k = 0\n' > "$cfg/bg.conf"
    printf 'hyp_spacing_m = 1\ngeo_box_scale = 1.5\n' > "$cfg/geo.conf"
    printf 'hyp_spacing_m = 1\nnone_k = 5\n' > "$cfg/nonek.conf"
    printf 'hyp_spacing_m = 1\nbg_frames = 100\nbg_k = 0\nvote_margin = 1\n' > "$cfg/star.conf"
    local rows=()
    want base && step "$name baselines" "$e/base/eval.json" "$bin/mmm-eval" --map "$d/cnn_paper.mmmmap" --map-log "$mlog" \
        --query-log "$qlog" --vocab "$d/map.vocab" --vpc bow,cnn --cnn "model=$models" \
        --config "$cfg/paper.conf" --report "$e/base" -q "$@"
    want base && rows+=("base:$e/base")
    local r
    for r in paper bg geo star; do
        want "$r" || continue
        step "$name bow $r" "$e/bow_$r/eval.json" "$bin/mmm-eval" --map "$d/map.mmmmap" --query-log "$qlog" \
            --vpc mmm-bow,index --config "$cfg/$r.conf" --report "$e/bow_$r" -q "$@"
        rows+=("$r:$e/bow_$r")
    done
    want spread && step "$name bow spread" "$e/bow_spread/eval.json" "$bin/mmm-eval" --map "$d/spread.mmmmap" \
        --query-log "$qlog" --vpc mmm-bow,index --config "$cfg/paper.conf" --report "$e/bow_spread" -q "$@"
    want spread && rows+=("spread:$e/bow_spread")
    want none && step "$name bow none" "$e/bow_none/eval.json" "$bin/mmm-eval" --map "$d/none.mmmmap" \
        --query-log "$qlog" --vpc mmm-bow,index --config "$cfg/paper.conf" --report "$e/bow_none" -q "$@"
    want none && rows+=("none:$e/bow_none")
    want nonek && step "$name bow nonek" "$e/bow_nonek/eval.json" "$bin/mmm-eval" --map "$d/none.mmmmap" \
        --query-log "$qlog" --vpc mmm-bow,index --config "$cfg/nonek.conf" --report "$e/bow_nonek" -q "$@"
    want nonek && rows+=("nonek:$e/bow_nonek")
    local bspec bm bc
    for bspec in box2:box2:paper box4:box4:paper box4s:box4:star; do
        IFS=: read -r r bm bc <<< "$bspec"
        want "$r" || continue
        step "$name bow $r" "$e/bow_$r/eval.json" "$bin/mmm-eval" --map "$d/$bm.mmmmap" \
            --query-log "$qlog" --vpc mmm-bow,index --config "$cfg/$bc.conf" --report "$e/bow_$r" -q "$@"
        rows+=("$r:$e/bow_$r")
    done
    for r in paper tagged context ctxg1; do
        if [ "$r" = paper ]; then want cnnpaper || continue; else want "$r" || continue; fi
        step "$name cnn $r" "$e/cnn_$r/eval.json" "$bin/mmm-eval" --map "$d/cnn_$r.mmmmap" --map-log "$mlog" \
            --query-log "$qlog" --vpc mmm-cnn --cnn "model=$models,crops=2" --config "$cfg/paper.conf" --report "$e/cnn_$r" -q "$@"
        rows+=("$r:$e/cnn_$r")
    done
    # live-crop rows: ROW:MAP (cnn_MAP.mmmmap):mmm-cnn options beyond the model
    local spec mp co
    for spec in "multi:ctxg1:crops=5" "grow:grow:crops=5" "bgp:bgp:crops=5" \
                "bgps:bgp:crops=5,none=2" "ctr:bgp:crops=5,center=100" \
                "ctrs:bgp:crops=5,center=100,none=2" "ctrg:bgpg:crops=5,center=100"; do
        IFS=: read -r r mp co <<< "$spec"
        want "$r" || continue
        step "$name cnn $r" "$e/cnn_$r/eval.json" "$bin/mmm-eval" --map "$d/cnn_$mp.mmmmap" --map-log "$mlog" \
            --query-log "$qlog" --vpc mmm-cnn --cnn "model=$models,$co" --config "$cfg/paper.conf" --report "$e/cnn_$r" -q "$@"
        rows+=("$r:$e/cnn_$r")
    done
    echo
    echo "## $name (map $(basename "$mlog") -> query $(basename "$qlog")); eval flags: $*"
    python3 - "$name" "$csv" "${rows[@]}" <<'PY'
import json, sys
name, csv = sys.argv[1], sys.argv[2]
out = open(csv, "a")
head = None
for arg in sys.argv[3:]:
    row, d = arg.split(":", 1)
    j = json.load(open(d + "/eval.json"))
    xs = j["topx"]
    if head is None:
        head = "%-8s %-10s %4s " % ("row", "method", "n") + " ".join("%-18s" % ("Top-%d" % x) for x in xs) + " %9s %8s" % ("bytes", "cpu_ms")
        print(head)
    for m in j["methods"]:
        cells = []
        for k, x in enumerate(xs):
            a = m["accuracy"][k]; lo = m.get("ci_lo", [None] * len(xs))[k]; hi = m.get("ci_hi", [None] * len(xs))[k]
            cells.append("n/a" if a is None else "%5.1f [%4.1f,%5.1f]" % (100 * a, 100 * (lo or 0), 100 * (hi or 0)))
            out.write("%s,%s,%s,%s,%d,%s,%s,%s,%d,%.2f\n" % (name, row, m["method"], m.get("n", m["runs_used"]), x,
                      "" if a is None else "%.6f" % a, "" if lo is None else "%.6f" % lo,
                      "" if hi is None else "%.6f" % hi, m["model_bytes"], m["cpu_ms_per_query"]))
        print("%-8s %-10s %4d " % (row, m["method"], m.get("n", m["runs_used"])) + " ".join("%-18s" % c for c in cells)
              + " %9d %8.1f" % (m["model_bytes"], m["cpu_ms_per_query"]))
    if row == "base":
        ch = j.get("chance")
        print("%-8s %-10s %4s " % ("", "chance", "") + " ".join("%-18s" % ("n/a" if c is None else "%5.1f" % (100 * c)) for c in ch))
PY
}
G_EVAL=(--start-every-m 2 --run-length-m 10 --nms-m 2 --correct-m 2 --topx 1,2,5,10,20)
S_EVAL=(--start-every-m 5 --run-length-m 20 --nms-m 5 --correct-m 5 --topx 1,2,5,10,20)
if [ "$only" != synth ]; then
    gp="$data/gardens_point"
    [ -d "$gp/day_left" ] && [ -d "$gp/night_right" ] || die "$gp/day_left and night_right not found (--data DIR or MMM_DATA_DIR)"
    for r in day_left night_right; do
        step "import $r" "$out/$r.lcmlog" "$bin/mmm-import" folder --images "$gp/$r" --spacing-m 1 \
            -o "$out/$r.lcmlog" -q
        make_map "$out/map_$r" "$out/$r.lcmlog" 10 --orb-pre patchnorm --orb-grid 200
    done
    pair gardens_day_to_night "$out/map_day_left" "$out/day_left.lcmlog" "$out/night_right.lcmlog" "${G_EVAL[@]}"
    pair gardens_night_to_day "$out/map_night_right" "$out/night_right.lcmlog" "$out/day_left.lcmlog" "${G_EVAL[@]}"
fi
if [ "$only" != gardens ]; then
    for seed in $seeds; do
        for k in 0 $seasons; do
            step "synth seed $seed season $k" "$out/s${seed}_season$k.lcmlog" "$bin/mmm-synth" --frames 1000 \
                --seed "$seed" --speed-mps 2 --jpeg 90 -q --season "$k" -o "$out/s${seed}_season$k.lcmlog"
        done
        make_map "$out/map_s$seed" "$out/s${seed}_season0.lcmlog" 50
        for k in $seasons; do
            pair "synth_s${seed}_0_to_$k" "$out/map_s$seed" "$out/s${seed}_season0.lcmlog" \
                "$out/s${seed}_season$k.lcmlog" "${S_EVAL[@]}"
        done
    done
fi
say "load: $(uptime)"
say "done: $csv"
