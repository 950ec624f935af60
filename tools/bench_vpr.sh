#!/usr/bin/env bash
# Place-recognition benchmark on a fixed matrix, end to end with tiny YOLO boxes:
#   gardens_point day_left -> night_right and night_right -> day_left (map = the first), and a
#   synthetic 2 km route, map season 0 -> query seasons 1, 2, 3 (same world seed).
# Chain per map: mmm-import | mmm-synth -> mmm-mapper --detector yolo -> mmm-segment -> mmm-vocab
# -> mmm-cnnproto (the paper's prototypes, and the issue-14 candidate) -> mmm-ocdtrain; per pair:
# mmm-eval --vpc bow,mmm-bow,index,cnn,mmm-cnn,ocd, the candidates MMM-CNN*, MMM-CNN*c (centred),
# MMM-CNN*g (grid 2, int8 prototypes), MMM-CNN*w (whole-image prototypes of the class images)
# and MMM-BOW* / MMM-index* (class background + vote margins), MMM-BOW*s / MMM-index*s (the same
# with the class ORB appearance drawn from the box grown 4x: the class with its surroundings)
# on the same runs, and mmm-diag's oracle row (the true classes given: the ceiling of the map).
# Prints one table per pair (its fixed flags on top), then the ratio summary and the goals;
# writes OUT/summary.csv.
#   tools/bench_vpr.sh [--only gardens|synth] [--out DIR] [--bin DIR] [--data DIR]
#                      [--frames N] [--seeds S[,S...]] [--reuse]
# --out: outputs (default out/bench_vpr, git-ignored). --bin: the programs (default build/bin).
# --data: the folder holding gardens_point/ ($MMM_DATA_DIR, else ../shared/data).
# --frames: synthetic frames a run, 0.5 m apart (default 4001: a 2000 m route).
# --seeds: synthetic world seeds (default 1; e.g. 1,2 checks a second world).
# --reuse: skip steps whose outputs exist and are newer than their inputs, with the same command.
# Progress and per-step times go to stderr; tables and the summary to stdout. Flags are fixed
# here: no tuning on outcomes. A failing step stops the run, naming the step and its log.
{
# The whole script is one brace group, read in full before it runs, so an edit of this file
# while a (long) benchmark runs cannot change or break that run.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
prog=bench_vpr
only=all; out="$here/out/bench_vpr"; bin="$here/build/bin"; reuse=0
data=${MMM_DATA_DIR:-$here/../shared/data}; frames=4001; seeds=1
models="$here/models"
usage() {
    echo "usage: tools/bench_vpr.sh [--only gardens|synth] [--out DIR] [--bin DIR] [--data DIR]" \
         "[--frames N] [--seeds S[,S...]] [--reuse]" >&2
    exit 2
}
while [ $# -gt 0 ]; do
    case "$1" in
        --only|--out|--bin|--data|--frames|--seeds) [ $# -ge 2 ] || usage ;;
    esac
    case "$1" in
        --only) only=$2; shift ;;
        --out) out=$2; shift ;;
        --bin) bin=$2; shift ;;
        --data) data=$2; shift ;;
        --frames) frames=$2; shift ;;
        --seeds) seeds=$2; shift ;;
        --reuse) reuse=1 ;;
        -h|--help) awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0"; exit 0 ;;
        *) usage ;;
    esac
    shift
done
die() { printf '%s: error: %s\n' "$prog" "$*" >&2; exit 1; }
say() { printf '%s: %s\n' "$prog" "$*" >&2; }
case "$only" in all|gardens|synth) ;; *) echo "$prog: --only must be gardens or synth" >&2; usage ;; esac
[[ "$frames" =~ ^[0-9]+$ ]] && [ "$frames" -ge 2 ] || { echo "$prog: --frames must be an integer >= 2" >&2; usage; }
[[ "$seeds" =~ ^[0-9]+(,[0-9]+)*$ ]] || { echo "$prog: --seeds must be a comma-separated list of integers" >&2; usage; }
command -v python3 >/dev/null 2>&1 || die "python3 not found (the summary needs it)"
mkdir -p "$out" || die "cannot create $out"
out=$(cd "$out" && pwd); bin=$(cd "$bin" 2>/dev/null && pwd) || die "--bin: no folder $bin"
for p in mmm-import mmm-synth mmm-mapper mmm-segment mmm-vocab mmm-cnnproto mmm-ocdtrain mmm-eval mmm-diag; do
    [ -x "$bin/$p" ] || die "$bin/$p was not built (cmake -S . -B build -G Ninja && ninja -C build)"
done
[ -f "$models/yolov3-tiny.weights" ] && [ -f "$models/yolov3-tiny.cfg" ] ||
    die "$models/yolov3-tiny.{cfg,weights} missing (tools/setup.sh)"
gp="$data/gardens_point"
if [ "$only" != synth ]; then
    for r in day_left night_right; do
        [ -d "$gp/$r" ] || die "$gp/$r not found (--data DIR or MMM_DATA_DIR)"
    done
fi
# one benchmark at a time per output folder
exec 9>"$out/.lock"
if command -v flock >/dev/null 2>&1; then
    flock -n 9 || die "another tools/bench_vpr.sh is writing $out (lock $out/.lock)"
fi

# ---- the fixed matrix: every flag of every pair, set once here --------------------------------
# tiny YOLO boxes for every map
MAPPER_FLAGS=(--detector yolo --model "$models")
CNNPROTO_CNN="model=$models,protos=1,context=0,grid=2" # the paper's class-mean prototypes
EVAL_VPC=bow,mmm-bow,index,cnn,mmm-cnn,ocd
# MMM-OCD (issue 19): tiny YOLO's heads fine-tuned on each map's classes (mmm-ocdtrain defaults)
OCDTRAIN_FLAGS=(--model "$models")
EVAL_CNN="model=$models,crops=2"
# the issue-14 candidate beside the paper's MMM-CNN (row MMM-CNN*; tools/bench_ablation.sh
# rows grow + bgp): prototypes pooled over the class box grown 4x with its surroundings, one per
# map image holding the class, 32 background prototypes ("none of the classes"), live crops at
# three scales; fixed before any 2 km outcome was seen
CAND_CNNPROTO="model=$models,context=1,protos=0,grid=1,grow=4,bgprotos=32"
CAND_EVAL_CNN="model=$models,crops=5"
# the grid-2 form (row MMM-CNN*g, session 11): the same prototypes pooled on a 2 x 2 grid (2048
# dimensions instead of 512) stored as int8 rows (q8=1, map format 7: the bytes of the 512 floats),
# centred as MMM-CNN*c; fixed on the Gardens pairs and the 200 m ablation worlds before any 2 km
# outcome was seen
CANDG_CNNPROTO="model=$models,context=1,protos=0,grid=2,grow=4,bgprotos=32,q8=1"
CANDG_EVAL_CNN="model=$models,crops=5,center=100"
# its centred form (row MMM-CNN*c, session 8): the same map and live crops, mmm-cnn center=100
# (every descriptor centred on its traversal's mean); 100 fixed on the Gardens pairs and the
# 200 m synthetic worlds before any 2 km outcome was seen
CAND2_EVAL_CNN="model=$models,crops=5,center=100"
# the whole-image form (row MMM-CNN*w, session 13; README "why MMM-CNN*g loses at night", row W1):
# MMM-CNN*g's prototypes with each region the whole map image that holds the class (align=1), the
# live image described whole (crops=1) and centred; chosen looking at the dense runs of worlds 1
# and 3 and at Gardens (those are not unseen for it; world 2 was its first unseen check)
CANDW_CNNPROTO="$CANDG_CNNPROTO,align=1"
CANDW_EVAL_CNN="model=$models,crops=1,center=100"
# the MMM-BOW / MMM-index candidate (rows MMM-BOW* and MMM-index*, session 9): the paper's map,
# the class background as the "none of the classes" outcome (bg_frames 100, bg_k 0) and matches
# weighed by their ratio-test margin (vote_margin 1); fixed on the ablation pairs (Gardens and
# three 200 m worlds, tools/bench_ablation.sh pairs) before any 2 km outcome was seen
CAND_BOW_CONF_TXT='hyp_spacing_m = 1
bg_frames = 100
bg_k = 0
vote_margin = 1'
# the paper's hypothesis spacing D_o = 1 m for every pair (mmm-eval's default follows the map's
# image spacing since issue 17: 0.5 m here; the figures in the README are D_o = 1 m)
EVAL_CONF="$out/eval_paper.conf"
# (rewritten only when it differs, so that --reuse does not take it for a newer input)
if [ "$(cat "$EVAL_CONF" 2>/dev/null)" != "hyp_spacing_m = 1" ]; then
    printf 'hyp_spacing_m = 1\n' > "$EVAL_CONF"
fi
# its surroundings form (rows MMM-BOW*s and MMM-index*s, session 14): the same localizer
# settings on a map whose class descriptors are drawn from each class box grown 4x about its
# centre (mmm-segment orb_box_scale 4; the same classes). 2 and 4 were fixed before any outcome
# was seen, 4 kept on the ablation pairs (Gardens and three 200 m worlds), then the 2 km routes
# of worlds 1-3 run with it; world 4 was its first unseen check
CANDS_SEG_CONF_TXT='orb_box_scale = 4'
CANDS_SEG_CONF="$out/segment_cands.conf"
if [ "$(cat "$CANDS_SEG_CONF" 2>/dev/null)" != "$CANDS_SEG_CONF_TXT" ]; then
    printf '%s\n' "$CANDS_SEG_CONF_TXT" > "$CANDS_SEG_CONF"
fi
CAND_BOW_CONF="$out/eval_candbow.conf"
if [ "$(cat "$CAND_BOW_CONF" 2>/dev/null)" != "$CAND_BOW_CONF_TXT" ]; then
    printf '%s\n' "$CAND_BOW_CONF_TXT" > "$CAND_BOW_CONF"
fi
# gardens_point: 200 frames a walk, 1 m a frame; day/night ORB front end as tools/gardens.sh;
# test runs every 2 m (about 90 overlapping runs) instead of gardens.sh's 10 m
G_IMPORT=(--spacing-m 1)
G_SEGMENT=(--orb-pre patchnorm --orb-grid 200)
G_EVAL=(--start-every-m 2 --run-length-m 10 --nms-m 2 --correct-m 2 --topx 1,2,5,10,20)
# synthetic: 5 m/s at 10 fps = 0.5 m a frame (4001 frames = 2000 m). The demo's 0.2 m a frame
# would need 10 001 frames for 2 km and make mmm-eval 2.5 times as long (it scores every query
# frame with all five classifiers); at 1 m a frame the tracker saturates (every frame refills its
# full 200 new corners, live tracks fall to 950 of 1500) and half as many classes per metre come
# out. At 0.5 m tracks live 3.6 m on average as at 0.2 m (4.0 m). mmm-segment defaults (FAST ORB).
S_SYNTH=(--speed-mps 5 --fps 10 --jpeg 90)
S_SEGMENT=()
S_EVAL=(--start-every-m 100 --run-length-m 10 --nms-m 10 --correct-m 10 --topx 10,20,50,100,200)
S_QUERY_SEASONS=(1 2 3)
BOXES="# boxes: tiny YOLO (models/yolov3-tiny)"

# ---- steps ------------------------------------------------------------------------------------
now() { date +%s.%N; }
t_start=$(now)
times_tsv="$out/times.tsv"
: > "$times_tsv"
pairs_tsv="$out/pairs.tsv"
: > "$pairs_tsv"
cur_step=""
trap 'rc=$?; if [ $rc -ne 0 ] && [ -n "$cur_step" ]; then say "stopped during step: $cur_step"; fi' EXIT
trap 'say "interrupted"; exit 130' INT TERM

# is every input file of the command older than the stamp? (file:// URLs are read as paths;
# the program itself and the output are not inputs)
inputs_older() {
    local stamp=$1 outp=$2; shift 2
    shift # the program
    local a p
    for a in "$@"; do
        p=${a#file://}; p=${p%%\?*}
        [ "$p" = "$outp" ] && continue
        if [ -f "$p" ] && [ "$p" -nt "$stamp" ]; then return 1; fi
    done
    return 0
}

# run_step LABEL OUTPUT LOG STDOUT_FILE CMD...: runs CMD with stdout to STDOUT_FILE and stderr to
# LOG, times it and records it in times.tsv; a failure stops the benchmark. OUTPUT.ok stamps a
# finished step with its command (--reuse skips it when the command is the same and no input
# is newer).
run_step() {
    local label=$1 outp=$2 log=$3 sout=$4; shift 4
    local stamp="$outp.ok" cmdline
    cmdline=$(printf '%q ' "$@")
    if [ "$reuse" = 1 ] && [ -e "$outp" ] && [ -f "$stamp" ] &&
       [ "$(cat "$stamp")" = "$cmdline" ] && inputs_older "$stamp" "$outp" "$@"; then
        local was="" newer=""
        [ -f "$outp.time" ] && was=$(cat "$outp.time")
        [ "$1" -nt "$stamp" ] && newer=" (note: $1 is newer than this output)"
        say "$label: reused ${outp#$out/}${was:+, took $was s when made}$newer"
        printf '%s\treused%s\t-\t%s\n' "$label" "${was:+ ($was)}" "${log#$out/}" >> "$times_tsv"
        return 0
    fi
    rm -f "$stamp" "$outp.time"
    cur_step="$label (log: $log)"
    say "$label ..."
    local t0 t1 rc=0 cpu=-
    t0=$(now)
    if [ -x /usr/bin/time ]; then
        /usr/bin/time -f '%U %S' -o "$log.time" "$@" > "$sout" 2> "$log" || rc=$?
        cpu=$(tail -n 1 "$log.time" 2>/dev/null | awk 'NF == 2 { printf "%.1f", $1 + $2 }')
        rm -f "$log.time"
    else
        "$@" > "$sout" 2> "$log" || rc=$?
    fi
    t1=$(now)
    local wall
    wall=$(awk -v a="$t0" -v b="$t1" 'BEGIN { printf "%.1f", b - a }')
    if [ "$rc" -ne 0 ]; then
        say "error: step '$label' failed (exit $rc after $wall s); log: $log"
        if [ -s "$log" ]; then
            say "last lines of $log:"
            tail -n 15 "$log" | sed 's/^/    /' >&2
        fi
        printf '%s\tFAILED\t%s\t%s\n' "$label" "$wall" "${log#$out/}" >> "$times_tsv"
        cur_step=""
        exit 1
    fi
    printf '%s\n' "$cmdline" > "$stamp"
    printf '%s\n' "$wall" > "$outp.time"
    printf '%s\t%s\t%s\t%s\n' "$label" "$wall" "${cpu:--}" "${log#$out/}" >> "$times_tsv"
    say "$label: done in $wall s (CPU ${cpu:--} s)"
    cur_step=""
}

# the mapper's JSON stats, and a warning when it lost frames or tracks
mapper_check() { # JSON SPACING_M
    python3 - "$1" "$2" <<'PY'
import json, sys
d = json.load(open(sys.argv[1])); sp = float(sys.argv[2]); c = d.get("counters", {})
n = max(d.get("frames", 0), 1); born = d.get("tracks_born", 0) / n
life = d.get("tracks_mean", 0) / born if born else float("inf")
print("# mapper: %d of %d frames processed, %.0f live tracks (cap %s), %.1f born a frame "
      "(mean life %.1f frames = %.1f m), %.1f boxes and %.0f edges a frame, %.2f frames/s"
      % (c.get("frames_processed", 0), c.get("frames_in", 0), d.get("tracks_mean", 0),
         c.get("tracks_cap", "?"), born, life, life * sp, d.get("boxes_per_frame", 0),
         d.get("edges_per_frame", 0), d.get("fps", 0)))
lost = c.get("frames_in", 0) - c.get("frames_processed", 0)
bad = ["%s %d" % (k, c[k]) for k in ("dropped_queue", "rejected_oversize", "bad_decode",
       "bad_pixfmt", "size_change", "bad_message", "utime_backwards", "bad_pose", "pose_missing",
       "edges_dropped", "publish_fail", "backend_error") if c.get(k, 0)]
if lost:
    bad.insert(0, "%d frames not processed" % lost)
if bad:
    print("# mapper WARNING: " + ", ".join(bad))
cap = ["%s %d" % (k, c[k]) for k in ("boxes_dropped", "boxes_unmatched", "boxes_invalid")
       if c.get(k, 0)]
if cap:
    print("# mapper note: " + ", ".join(cap) + " (boxes over the per-frame capacity or unmatched)")
PY
}

segment_line() { # JSON
    python3 - "$1" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
print("# segment: C %s, R_i %.1f %%, R_p %.2f %%, %s map images, %s trajectories, map %s bytes "
      "(front end: pre %s, grid %s)" % (d.get("C"), 100 * d.get("R_i", 0), 100 * d.get("R_p", 0),
      d.get("images"), d.get("trajectories"), d.get("map_bytes"), d.get("orb_pre"),
      d.get("orb_grid")))
PY
}

# map_chain TAG DIR LOG SPACING_M SEGMENT_FLAGS...: mapper -> segment -> vocab -> cnnproto in DIR
map_chain() {
    local tag=$1 dir=$2 log=$3; shift 3
    shift # spacing (for the summary lines only)
    mkdir -p "$dir"
    run_step "$tag: mmm-mapper (tiny YOLO)" "$dir/edges.lcmlog" "$dir/mapper.log" "$dir/mapper.json" \
        "$bin/mmm-mapper" --lcm-url "file://$log?speed=0" --out-url "file://$dir/edges.lcmlog?mode=w" \
        "${MAPPER_FLAGS[@]}"
    run_step "$tag: mmm-segment" "$dir/map.mmmmap" "$dir/segment.log" "$dir/segment.json" \
        "$bin/mmm-segment" --edges "$dir/edges.lcmlog" --camera "$log" -o "$dir/map.mmmmap" \
        --report "$dir/segments" --no-baselines "$@"
    local c
    c=$(python3 -c 'import json,sys; print(json.load(open(sys.argv[1])).get("C", "?"))' \
        "$dir/segment.json" 2>/dev/null || echo "?")
    if [ "$c" = 0 ]; then
        rm -f "$dir/map.mmmmap.ok"
        die "step '$tag: mmm-segment' made no place class (C 0; $dir/segment.json, log: $dir/segment.log): nothing to evaluate"
    fi
    run_step "$tag: mmm-segment (candidate MMM-BOW*s)" "$dir/map_cands.mmmmap" "$dir/segment_cands.log" \
        "$dir/segment_cands.json" \
        "$bin/mmm-segment" --edges "$dir/edges.lcmlog" --camera "$log" -o "$dir/map_cands.mmmmap" \
        --no-baselines --config "$CANDS_SEG_CONF" "$@"
    run_step "$tag: mmm-vocab" "$dir/map.vocab" "$dir/vocab.log" "$dir/vocab.json" \
        "$bin/mmm-vocab" --map "$dir/map.mmmmap" --map-log "$log" -o "$dir/map.vocab"
    run_step "$tag: mmm-cnnproto" "$dir/map_cnn.mmmmap" "$dir/cnnproto.log" "$dir/cnnproto.json" \
        "$bin/mmm-cnnproto" --map "$dir/map.mmmmap" --map-log "$log" -o "$dir/map_cnn.mmmmap" \
        --cnn "$CNNPROTO_CNN"
    run_step "$tag: mmm-cnnproto (candidate MMM-CNN*)" "$dir/map_cand.mmmmap" "$dir/cnnproto_cand.log" \
        "$dir/cnnproto_cand.json" \
        "$bin/mmm-cnnproto" --map "$dir/map.mmmmap" --map-log "$log" -o "$dir/map_cand.mmmmap" \
        --cnn "$CAND_CNNPROTO"
    run_step "$tag: mmm-cnnproto (candidate MMM-CNN*g)" "$dir/map_candg.mmmmap" \
        "$dir/cnnproto_candg.log" "$dir/cnnproto_candg.json" \
        "$bin/mmm-cnnproto" --map "$dir/map.mmmmap" --map-log "$log" -o "$dir/map_candg.mmmmap" \
        --cnn "$CANDG_CNNPROTO"
    run_step "$tag: mmm-cnnproto (candidate MMM-CNN*w)" "$dir/map_candw.mmmmap" \
        "$dir/cnnproto_candw.log" "$dir/cnnproto_candw.json" \
        "$bin/mmm-cnnproto" --map "$dir/map.mmmmap" --map-log "$log" -o "$dir/map_candw.mmmmap" \
        --cnn "$CANDW_CNNPROTO"
    run_step "$tag: mmm-ocdtrain" "$dir/map_cnn.mmmmap.ocd.cfg" "$dir/ocdtrain.log" \
        "$dir/ocdtrain.json" \
        "$bin/mmm-ocdtrain" --map "$dir/map_cnn.mmmmap" --map-log "$log" \
        -o "$dir/map_cnn.mmmmap.ocd" "${OCDTRAIN_FLAGS[@]}"
}

ocd_line() { # JSON
    python3 - "$1" <<'PY'
import json, sys
d = json.load(open(sys.argv[1]))
print("# ocdtrain: %s classes, %s images (%s train / %s val, %s val boxes), val mAP@0.5 %.3f "
      "(start %.3f) at epoch %s of %s, features %.1f s, training %.1f s"
      % (d.get("classes"), d.get("images"), d.get("train"), d.get("val"), d.get("val_boxes"),
         d.get("val_map50", 0), d.get("start_val_map50", 0), d.get("best_epoch"),
         d.get("epochs"), d.get("features_ms", 0) / 1e3, d.get("train_ms", 0) / 1e3))
PY
}

# eval_pair NAME MAPDIR MAPLOG QUERYLOG SPACING_M HEADER_LINES EVAL_FLAGS...
eval_pair() {
    local name=$1 mdir=$2 mlog=$3 qlog=$4 sp=$5 header=$6; shift 6
    local edir
    edir=${name// -> /_to_}; edir=${edir// /_}
    edir="$out/eval/$(printf '%s' "$edir" | tr -c 'A-Za-z0-9_.-' '_')"
    mkdir -p "$edir"
    run_step "$name: mmm-eval" "$edir/eval.txt" "$edir/eval.log" "$edir/eval.txt" \
        "$bin/mmm-eval" --map "$mdir/map_cnn.mmmmap" --map-log "$mlog" --query-log "$qlog" \
        --vocab "$mdir/map.vocab" --vpc "$EVAL_VPC" --cnn "$EVAL_CNN" --config "$EVAL_CONF" --report "$edir/report" "$@"
    [ -f "$edir/report/eval.json" ] || die "step '$name: mmm-eval' wrote no $edir/report/eval.json (log: $edir/eval.log)"
    # the candidates on their maps, same runs: ROW:OUTPUT NAME:MAP:mmm-cnn options
    local spec row tag co cmap
    for spec in "MMM-CNN*:cand:map_cand:$CAND_EVAL_CNN" "MMM-CNN*c:cand2:map_cand:$CAND2_EVAL_CNN" \
                "MMM-CNN*g:candg:map_candg:$CANDG_EVAL_CNN" \
                "MMM-CNN*w:candw:map_candw:$CANDW_EVAL_CNN"; do
        row=${spec%%:*}; spec=${spec#*:}; tag=${spec%%:*}; spec=${spec#*:}
        cmap=${spec%%:*}; co=${spec#*:}
        run_step "$name: mmm-eval (candidate $row)" "$edir/$tag.txt" "$edir/$tag.log" "$edir/$tag.txt" \
            "$bin/mmm-eval" --map "$mdir/$cmap.mmmmap" --map-log "$mlog" --query-log "$qlog" \
            --vpc mmm-cnn --cnn "$co" --config "$EVAL_CONF" --report "$edir/$tag" "$@"
        [ -f "$edir/$tag/eval.json" ] || die "step '$name: mmm-eval (candidate $row)' wrote no $edir/$tag/eval.json (log: $edir/$tag.log)"
    done
    run_step "$name: mmm-eval (candidate MMM-BOW*, MMM-index*)" "$edir/cand3.txt" "$edir/cand3.log" \
        "$edir/cand3.txt" \
        "$bin/mmm-eval" --map "$mdir/map.mmmmap" --query-log "$qlog" --vpc mmm-bow,index \
        --config "$CAND_BOW_CONF" --report "$edir/cand3" "$@"
    [ -f "$edir/cand3/eval.json" ] || die "step '$name: mmm-eval (candidate MMM-BOW*)' wrote no $edir/cand3/eval.json (log: $edir/cand3.log)"
    run_step "$name: mmm-eval (candidate MMM-BOW*s, MMM-index*s)" "$edir/cands.txt" "$edir/cands.log" \
        "$edir/cands.txt" \
        "$bin/mmm-eval" --map "$mdir/map_cands.mmmmap" --query-log "$qlog" --vpc mmm-bow,index \
        --config "$CAND_BOW_CONF" --report "$edir/cands" "$@"
    [ -f "$edir/cands/eval.json" ] || die "step '$name: mmm-eval (candidate MMM-BOW*s)' wrote no $edir/cands/eval.json (log: $edir/cands.log)"
    # the ceiling the map's class layout allows: the MCL fed the true classes of every query
    # frame (mmm-diag's oracle row; it needs a classifier to run, mmm-bow, whose rows are unused)
    run_step "$name: mmm-diag (oracle)" "$edir/diag.txt" "$edir/diag.log" "$edir/diag.txt" \
        "$bin/mmm-diag" --map "$mdir/map.mmmmap" --query-log "$qlog" --vpc mmm-bow \
        --config "$EVAL_CONF" --out "$edir/diag" "$@"
    grep -q '^oracle ' "$edir/diag.txt" || die "step '$name: mmm-diag' printed no oracle row (log: $edir/diag.log)"
    {
        echo
        echo "## $name"
        echo "$BOXES"
        printf '%s\n' "$header"
        echo "# eval:    --vpc $EVAL_VPC --cnn ${EVAL_CNN/$models/models} $* (hyp_spacing_m = 1)"
        mapper_check "$mdir/mapper.json" "$sp"
        segment_line "$mdir/segment.json"
        ocd_line "$mdir/ocdtrain.json"
        cat "$edir/eval.txt"
        echo "# candidate MMM-CNN* (issue 14): mmm-cnnproto --cnn ${CAND_CNNPROTO/$models/models}; mmm-eval --vpc mmm-cnn --cnn ${CAND_EVAL_CNN/$models/models}, same runs:"
        grep '^MMM-CNN ' "$edir/cand.txt" | sed 's/^MMM-CNN /MMM-CNN*/'
        echo "# candidate MMM-CNN*c: the same map, mmm-eval --vpc mmm-cnn --cnn ${CAND2_EVAL_CNN/$models/models} (descriptors centred on their traversal's mean), same runs:"
        grep '^MMM-CNN ' "$edir/cand2.txt" | sed 's/^MMM-CNN  /MMM-CNN*c/'
        echo "# candidate MMM-CNN*g: mmm-cnnproto --cnn ${CANDG_CNNPROTO/$models/models} (2 x 2 grid, int8 prototypes); mmm-eval --vpc mmm-cnn --cnn ${CANDG_EVAL_CNN/$models/models}, same runs:"
        grep '^MMM-CNN ' "$edir/candg.txt" | sed 's/^MMM-CNN  /MMM-CNN*g/'
        echo "# candidate MMM-CNN*w: mmm-cnnproto --cnn ${CANDW_CNNPROTO/$models/models} (whole-image prototypes of the class images); mmm-eval --vpc mmm-cnn --cnn ${CANDW_EVAL_CNN/$models/models}, same runs:"
        grep '^MMM-CNN ' "$edir/candw.txt" | sed 's/^MMM-CNN  /MMM-CNN*w/'
        echo "# candidates MMM-BOW* / MMM-index*: the same map as MMM-BOW, mmm-eval --vpc mmm-bow,index --config ($(tr '\n' ',' < "$CAND_BOW_CONF" | sed 's/,$//; s/,/, /g')), same runs:"
        grep -E '^MMM-(BOW|index) ' "$edir/cand3.txt" | sed -E 's/^MMM-BOW   /MMM-BOW*  /; s/^MMM-index /MMM-index*/'
        echo "# candidates MMM-BOW*s / MMM-index*s: mmm-segment --config ($CANDS_SEG_CONF_TXT) (the same classes, their ORB appearance from the box grown 4x), the MMM-BOW* settings, same runs:"
        grep -E '^MMM-(BOW|index) ' "$edir/cands.txt" | sed -E 's/^MMM-BOW   /MMM-BOW*s /; s/^MMM-index  /MMM-index*s/'
        echo "# oracle (mmm-diag): the MCL fed the true classes of every query frame, the most any classifier can reach on this map's classes (same runs; no interval):"
        grep '^oracle ' "$edir/diag.txt"
    }
    printf '%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\t%s\n' "$name" "$edir/report/eval.json" "$edir/cand/eval.json" \
        "$edir/diag.txt" "$edir/cand2/eval.json" "$edir/cand3/eval.json" "$edir/candg/eval.json" \
        "$edir/candw/eval.json" "$edir/cands/eval.json" \
        >> "$pairs_tsv"
}

say "start $(date '+%F %T'); load: $(uptime)"
say "bin $bin; out $out; matrix: ${only/all/gardens + synth}; synthetic $frames frames, seeds $seeds"
echo "# tools/bench_vpr.sh: $(date '+%F %T'), $(nproc 2>/dev/null || echo '?') cores, git $(git -C "$here" rev-parse --short HEAD 2>/dev/null || echo '?')$(git -C "$here" diff --quiet 2>/dev/null || echo ' (+ uncommitted edits)')"
echo "# load at start: $(uptime | sed 's/.*load average: //')"
echo "# bin: $bin; out: $out"
echo "# matrix: ${only/all/gardens + synth}; synthetic $frames frames a run at 0.5 m a frame, seeds $seeds"

# ---- 1. gardens_point, both ways ---------------------------------------------------------------
if [ "$only" != synth ]; then
    gd="$out/gardens"
    mkdir -p "$gd"
    for r in day_left night_right; do
        run_step "gardens $r: mmm-import" "$gd/$r.lcmlog" "$gd/import_$r.log" "$gd/import_$r.json" \
            "$bin/mmm-import" folder --images "$gp/$r" "${G_IMPORT[@]}" -o "$gd/$r.lcmlog"
    done
    for r in day_left night_right; do
        map_chain "gardens map $r" "$gd/map_$r" "$gd/$r.lcmlog" 1 "${G_SEGMENT[@]}"
    done
    for pr in "day_left night_right" "night_right day_left"; do
        set -- $pr
        hdr="# map:     gardens_point/$1 (mmm-import folder ${G_IMPORT[*]}), query gardens_point/$2
# mapper:  ${MAPPER_FLAGS[*]/#$models/models}
# segment: ${G_SEGMENT[*]} --no-baselines; cnnproto: --cnn ${CNNPROTO_CNN/$models/models}"
        eval_pair "gardens $1 -> $2" "$gd/map_$1" "$gd/$1.lcmlog" "$gd/$2.lcmlog" 1 "$hdr" \
            "${G_EVAL[@]}"
    done
fi

# ---- 2. synthetic 2 km, season 0 -> 1, 2, 3 ----------------------------------------------------
if [ "$only" != gardens ]; then
    route=$(awk -v n="$frames" 'BEGIN { printf "%.1f", (n - 1) * 0.5 }')
    awk -v r="$route" 'BEGIN { exit !(r < 2000) }' &&
        say "note: --frames $frames gives a $route m route, shorter than the matrix's 2 km"
    # about 100 kB a synthetic JPEG frame, four logs a seed
    nlogs=0
    for seed in ${seeds//,/ }; do
        for k in 0 "${S_QUERY_SEASONS[@]}"; do
            [ "$reuse" = 1 ] && [ -f "$out/synth_seed$seed/season$k.lcmlog.ok" ] || nlogs=$((nlogs + 1))
        done
    done
    need_mb=$(( frames * nlogs / 10 + 100 ))
    free_mb=$(df -Pm "$out" | awk 'NR == 2 { print $4 }')
    if [ -n "$free_mb" ] && [ "$free_mb" -lt "$need_mb" ]; then
        die "about $need_mb MB needed for the synthetic logs in $out, $free_mb MB free"
    fi
    for seed in ${seeds//,/ }; do
        sd="$out/synth_seed$seed"
        mkdir -p "$sd"
        for k in 0 "${S_QUERY_SEASONS[@]}"; do
            run_step "synth seed $seed season $k: mmm-synth" "$sd/season$k.lcmlog" \
                "$sd/synth_season$k.log" "$sd/synth_season$k.json" \
                "$bin/mmm-synth" --frames "$frames" --season "$k" --seed "$seed" "${S_SYNTH[@]}" \
                -o "$sd/season$k.lcmlog"
        done
        map_chain "synth seed $seed map season 0" "$sd/map" "$sd/season0.lcmlog" 0.5 ${S_SEGMENT[@]+"${S_SEGMENT[@]}"}
        for k in "${S_QUERY_SEASONS[@]}"; do
            hdr="# map:     mmm-synth --seed $seed --season 0 --frames $frames ${S_SYNTH[*]} ($route m, 0.5 m a frame), query the same with --season $k
# mapper:  ${MAPPER_FLAGS[*]/#$models/models}
# segment: ${S_SEGMENT[*]:-(defaults)} --no-baselines; cnnproto: --cnn ${CNNPROTO_CNN/$models/models}"
            eval_pair "synth seed $seed season 0 -> $k" "$sd/map" "$sd/season0.lcmlog" \
                "$sd/season$k.lcmlog" 0.5 "$hdr" "${S_EVAL[@]}"
        done
    done
fi

# ---- summary -----------------------------------------------------------------------------------
echo
python3 - "$pairs_tsv" "$out/summary.csv" <<'PY'
import csv, json, math, sys

pairs = [l.rstrip("\n").split("\t") for l in open(sys.argv[1]) if l.strip()]

def num(v):
    """a number from eval.json: plain, null, or a string cell like '36.1 [21.9,53.1]' / 'n/a'"""
    if v is None:
        return None
    if isinstance(v, (int, float)):
        return float(v) if math.isfinite(v) else None
    s = str(v).strip().split()  # a table cell: percent
    try:
        return float(s[0]) / 100 if s else None
    except ValueError:
        return None

def methods_of(path):
    """method name -> its entry in an eval.json ({} when the file is missing or unreadable)"""
    try:
        return {e.get("method"): e for e in json.load(open(path)).get("methods", [])}
    except (OSError, ValueError):
        return {}

def pct(v):
    return "n/a" if v is None else "%.1f" % (100 * v)

def ratio(a, b):
    return None if a is None or b is None or b == 0 else a / b

def rtxt(r):
    return "n/a" if r is None else "%.2f" % r

rows = []  # pair, x, quantity, value, goal, verdict

def bow_rows(name, x, *cands):
    """summary rows of MMM-BOW / MMM-index candidates: (row, Top-X, ratio to BOW) each"""
    for q, v, _ in cands:
        rows.append([name, x, q + " Top-X %", "" if v is None else "%.1f" % (100 * v), "", ""])
    for q, _, r in cands:
        rows.append([name, x, q + "/BOW", "" if r is None else "%.4f" % r, "", ""])
print("# summary: ratios of the minimal map rows to their full-map baselines (Top-X accuracy ratio; "
      "n/a: the denominator is 0 or missing)")
fmt = ("%-32s %5s %7s %7s %7s %7s %7s %11s %13s %11s %7s %8s %12s %9s %13s %8s %12s %7s %10s"
       " %9s %13s %9s %13s %9s %13s %8s %11s")
hdr = fmt % (
    "pair", "X", "BOW", "MMM-BOW", "index", "CNN", "MMM-CNN", "MMMBOW/BOW", "MMMindex/BOW", "MMMCNN/CNN",
    "MMM-OCD", "MMM-CNN*", "MMMCNN*/CNN", "MMM-CNN*c", "MMMCNN*c/CNN", "MMM-BOW*", "MMMBOW*/BOW",
    "index*", "index*/BOW", "MMM-CNN*g", "MMMCNN*g/CNN", "MMM-CNN*w", "MMMCNN*w/CNN",
    "MMM-BOW*s", "MMMBOW*s/BOW", "index*s", "index*s/BOW")
print(hdr)
goals_txt = []
for pr in pairs:
    name, path = pr[0], pr[1]
    try:
        d = json.load(open(path))
    except (OSError, ValueError) as e:
        print("%-32s   (no eval.json: %s)" % (name, e))
        continue
    xs = d.get("topx", [])
    m = {e.get("method"): e for e in d.get("methods", [])}
    oracle = []  # mmm-diag's oracle row: n, then Top-X % in the order of xs
    if len(pr) > 3:
        try:
            for line in open(pr[3]):
                f = line.split()
                if f and f[0] == "oracle":
                    oracle = [float(v) / 100 if v != "n/a" else None for v in f[2:]]
        except (OSError, ValueError):
            oracle = []
    # the candidates' evals (same runs): column of pairs.tsv, method in it -> row name
    for col, meth, row in ((2, "MMM-CNN", "MMM-CNN*"), (4, "MMM-CNN", "MMM-CNN*c"),
                           (6, "MMM-CNN", "MMM-CNN*g"), (7, "MMM-CNN", "MMM-CNN*w"),
                           (5, "MMM-BOW", "MMM-BOW*"),
                           (5, "MMM-index", "MMM-index*"),
                           (8, "MMM-BOW", "MMM-BOW*s"), (8, "MMM-index", "MMM-index*s")):
        c = methods_of(pr[col]) if len(pr) > col else {}
        if meth in c:
            m[row] = c[meth]
    def acc(meth, i):
        e = m.get(meth)
        if not e:
            return None
        a = e.get("accuracy") or []
        return num(a[i]) if i < len(a) else None
    def nruns(meth):
        e = m.get(meth)
        if not e:
            return None
        return e.get("n", e.get("runs_used"))
    for i, x in enumerate(xs):
        b, mb, mi, c, mc = (acc(k, i) for k in ("BOW", "MMM-BOW", "MMM-index", "CNN", "MMM-CNN"))
        r1, r2, r3 = ratio(mb, b), ratio(mi, b), ratio(mc, c)
        mo = acc("MMM-OCD", i)
        ms = acc("MMM-CNN*", i)
        r4 = ratio(ms, c)
        mz = acc("MMM-CNN*c", i)
        r5 = ratio(mz, c)
        mb2, mi2 = acc("MMM-BOW*", i), acc("MMM-index*", i)
        r6, r7 = ratio(mb2, b), ratio(mi2, b)
        mg = acc("MMM-CNN*g", i)
        r8 = ratio(mg, c)
        mw = acc("MMM-CNN*w", i)
        r9 = ratio(mw, c)
        mb3, mi3 = acc("MMM-BOW*s", i), acc("MMM-index*s", i)
        r10, r11 = ratio(mb3, b), ratio(mi3, b)
        print(fmt % (
            name, x, pct(b), pct(mb), pct(mi), pct(c), pct(mc), rtxt(r1), rtxt(r2), rtxt(r3), pct(mo),
            pct(ms), rtxt(r4), pct(mz), rtxt(r5), pct(mb2), rtxt(r6), pct(mi2), rtxt(r7), pct(mg),
            rtxt(r8), pct(mw), rtxt(r9), pct(mb3), rtxt(r10), pct(mi3), rtxt(r11)))
        bow_rows(name, x, ("MMM-BOW*s", mb3, r10), ("MMM-index*s", mi3, r11))
        rows.append([name, x, "MMM-CNN*w Top-X %", "" if mw is None else "%.1f" % (100 * mw), "", ""])
        rows.append([name, x, "MMM-CNN*w/CNN", "" if r9 is None else "%.4f" % r9, "", ""])
        rows.append([name, x, "MMM-CNN*g Top-X %", "" if mg is None else "%.1f" % (100 * mg), "", ""])
        rows.append([name, x, "MMM-CNN*g/CNN", "" if r8 is None else "%.4f" % r8, "", ""])
        bow_rows(name, x, ("MMM-BOW*", mb2, r6), ("MMM-index*", mi2, r7))
        rows.append([name, x, "MMM-CNN*c Top-X %", "" if mz is None else "%.1f" % (100 * mz), "", ""])
        rows.append([name, x, "MMM-CNN*c/CNN", "" if r5 is None else "%.4f" % r5, "", ""])
        rows.append([name, x, "MMM-OCD Top-X %", "" if mo is None else "%.1f" % (100 * mo), "", ""])
        rows.append([name, x, "MMM-CNN* Top-X %", "" if ms is None else "%.1f" % (100 * ms), "", ""])
        rows.append([name, x, "MMM-CNN*/CNN", "" if r4 is None else "%.4f" % r4, "", ""])
        for q, v in (("BOW", b), ("MMM-BOW", mb), ("MMM-index", mi), ("CNN", c), ("MMM-CNN", mc)):
            rows.append([name, x, q + " Top-X %", "" if v is None else "%.1f" % (100 * v), "", ""])
        for q, v in (("MMM-BOW/BOW", r1), ("MMM-index/BOW", r2), ("MMM-CNN/CNN", r3)):
            rows.append([name, x, q, "" if v is None else "%.4f" % v, "", ""])
    # goals (issue): at the two smallest X; point values (a >= k*b, so a 0 baseline still counts)
    g = ["%s  (runs used: %s)" % (name, ", ".join("%s %s" % (k, nruns(k)) for k in
         ("BOW", "MMM-BOW", "MMM-index", "CNN", "MMM-CNN", "MMM-CNN*", "MMM-CNN*c", "MMM-CNN*g",
          "MMM-CNN*w", "MMM-BOW*", "MMM-index*", "MMM-BOW*s", "MMM-index*s") if k in m))]
    order = sorted(range(len(xs)), key=lambda i: xs[i])[:2]
    for num_m, den_m, k in (("MMM-BOW", "BOW", 0.8), ("MMM-CNN", "CNN", 0.8), ("MMM-index", "BOW", 0.6),
                            ("MMM-CNN*", "CNN", 0.8), ("MMM-CNN*c", "CNN", 0.8),
                            ("MMM-CNN*g", "CNN", 0.8), ("MMM-CNN*w", "CNN", 0.8),
                            ("MMM-BOW*", "BOW", 0.8), ("MMM-index*", "BOW", 0.6),
                            ("MMM-BOW*s", "BOW", 0.8), ("MMM-index*s", "BOW", 0.6)):
        if num_m not in m and "*" in num_m:
            continue
        for i in order:
            a, b = acc(num_m, i), acc(den_m, i)
            if a is None or b is None:
                v = "n/a (%s missing)" % (num_m if a is None else den_m)
                ok = "n/a"
            else:
                ok = "met" if a + 1e-9 >= k * b else "NOT met"
                if b == 0:
                    ok += " (trivially: %s is 0)" % den_m
                v = "%s %s vs %.1f x %s %s = %s" % (num_m, pct(a), k, den_m, pct(b), pct(k * b))
                if i < len(oracle) and oracle[i] is not None:
                    v += " (oracle %s%s)" % (pct(oracle[i]), ": above what the classes allow"
                                             if oracle[i] + 1e-9 < k * b else "")
            g.append("  %-36s %-8s %s" % ("%s >= %.1f x %s at Top-%s" % (num_m, k, den_m, xs[i]), ok, v))
            rows.append([name, xs[i], "%s >= %.1f x %s" % (num_m, k, den_m),
                         "" if a is None else "%.4f" % a,
                         "" if b is None else ">= %.4f" % (k * b), ok])
    ri = num(d.get("r_i"))
    ok = "n/a" if ri is None else ("met" if ri <= 0.30 + 1e-9 else "NOT met")
    g.append("  %-36s %-8s R_i %s %% (%s classes, %s map images)" % ("R_i <= 30 %", ok, pct(ri),
             d.get("classes"), d.get("map_images")))
    rows.append([name, "", "R_i", "" if ri is None else "%.4f" % ri, "<= 0.30", ok])
    bb = num(m.get("BOW", {}).get("model_bytes"))
    for meth in ("MMM-BOW", "MMM-index", "MMM-CNN", "MMM-CNN*", "MMM-CNN*c", "MMM-CNN*g", "MMM-CNN*w",
                 "MMM-BOW*s", "MMM-index*s"):
        if meth not in m and "*" in meth:
            continue
        mbytes = num(m.get(meth, {}).get("model_bytes"))
        sh = ratio(mbytes, bb)
        ok = "n/a" if sh is None else ("met" if sh <= 0.12 + 1e-12 else "NOT met")
        g.append("  %-36s %-8s %s bytes = %s of BOW's %s" % (
            "%s map bytes <= 12 %% of BOW" % meth, ok, "n/a" if mbytes is None else "%d" % mbytes,
            "n/a" if sh is None else "%.2f %%" % (100 * sh), "n/a" if bb is None else "%d" % bb))
        rows.append([name, "", "%s bytes / BOW bytes" % meth, "" if sh is None else "%.5f" % sh,
                     "<= 0.12", ok])
    goals_txt.append(g)
print()
print("# goals (issue), point values at the two smallest X:")
for g in goals_txt:
    print("\n".join(g))
with open(sys.argv[2], "w", newline="") as f:
    w = csv.writer(f)
    w.writerow(["pair", "x", "quantity", "value", "goal", "verdict"])
    w.writerows(rows)
PY
echo "# wrote $out/summary.csv"

# ---- times -------------------------------------------------------------------------------------
echo
echo "# wall time per step (s; CPU = user + sys of the program)"
awk -F'\t' '{ printf "%-58s %16s  CPU %8s  %s\n", $1, $2, $3, $4 }' "$times_tsv"
t_end=$(now)
total=$(awk -v a="$t_start" -v b="$t_end" 'BEGIN { printf "%.1f", b - a }')
echo "# total wall time: $total s"
echo "# load at end: $(uptime | sed 's/.*load average: //')"
say "done in $total s; load: $(uptime)"
exit 0
}
