#!/usr/bin/env bash
# Cost against route length (issue 16): the synthetic chain end to end at several route lengths,
# every stage timed with /usr/bin/time -v (wall, CPU = user + sys, peak RSS).
#   mmm-synth (map season 0, query season K; 0.5 m a frame: --speed-mps 5 --fps 10 --jpeg 90)
#   -> mmm-mapper --detector yolo --model models -> mmm-segment -> mmm-vocab -> mmm-cnnproto
#   -> mmm-eval --vpc bow,mmm-bow,index,cnn,mmm-cnn with the paper's flags (--start-every-m 100
#      --run-length-m 10 --nms-m 10 --correct-m 10 --topx 10,20,50,100,200, D_o = 1 m) and
#      tools/bench_vpr.sh's --cnn model=models,crops=2.
# Prints the table (stage x length: wall s, CPU s, peak RSS MiB), each stage's log-log slope of
# wall time, CPU time and peak RSS against route length (least squares over the lengths given), the
# whole chain's time, and the per-query times of every classifier (mmm-eval's ms/query and
# cpu_ms/q) at each length; writes OUT/scale.csv, OUT/classifiers.csv and OUT/scale.png (log-log,
# Debian's python3-matplotlib). The load average is printed at the start and the end.
#   tools/bench_scale.sh [--lengths KM[,KM...]] [--out DIR] [--bin DIR] [--models DIR]
#                        [--seed S] [--query-season K] [--reuse]
# --lengths: route lengths in km (default 0.2,1,5: 401, 2001 and 10001 frames).
# --out: outputs (default out/bench_scale, git-ignored); one folder per length.
# --bin: the programs (default build/bin). --models: tiny YOLO (default models).
# --seed: world seed (default 1). --query-season: 1 overcast (default), 2 autumn, 3 night.
# --reuse: keep the steps already done with the same command (their recorded times are shown),
#          so an interrupted long run resumes.
# Goals (issue 16): every stage's slope <= 1.1; the 5 km chain <= 45 min on 2 cores; every
# program <= 2 GiB peak RSS. A failing step stops the run, naming the step and its log.
{
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
prog=bench_scale
lengths=0.2,1,5; out="$here/out/bench_scale"; bin="$here/build/bin"; models="$here/models"
seed=1; qseason=1; reuse=0
usage() {
    echo "usage: tools/bench_scale.sh [--lengths KM[,KM...]] [--out DIR] [--bin DIR]" \
         "[--models DIR] [--seed S] [--query-season K] [--reuse]" >&2
    exit 2
}
while [ $# -gt 0 ]; do
    case "$1" in
        --lengths|--out|--bin|--models|--seed|--query-season) [ $# -ge 2 ] || usage ;;
    esac
    case "$1" in
        --lengths) lengths=$2; shift ;;
        --out) out=$2; shift ;;
        --bin) bin=$2; shift ;;
        --models) models=$2; shift ;;
        --seed) seed=$2; shift ;;
        --query-season) qseason=$2; shift ;;
        --reuse) reuse=1 ;;
        -h|--help) awk 'NR > 1 && /^#/ { sub(/^# ?/, ""); print; next } NR > 1 { exit }' "$0"; exit 0 ;;
        *) usage ;;
    esac
    shift
done
die() { printf '%s: error: %s\n' "$prog" "$*" >&2; exit 1; }
say() { printf '%s: %s\n' "$prog" "$*" >&2; }
[[ "$lengths" =~ ^[0-9]+(\.[0-9]+)?(,[0-9]+(\.[0-9]+)?)*$ ]] ||
    { echo "$prog: --lengths must be a comma-separated list of km values" >&2; usage; }
[[ "$seed" =~ ^[0-9]+$ ]] || { echo "$prog: --seed must be an integer" >&2; usage; }
[[ "$qseason" =~ ^[1-3]$ ]] || { echo "$prog: --query-season must be 1, 2 or 3" >&2; usage; }
[ -x /usr/bin/time ] || die "/usr/bin/time not found (Debian package time)"
py=/usr/bin/python3
[ -x "$py" ] && "$py" -c 'import matplotlib' 2>/dev/null ||
    die "$py with matplotlib not found (Debian package python3-matplotlib)"
mkdir -p "$out" || die "cannot create $out"
out=$(cd "$out" && pwd); bin=$(cd "$bin" 2>/dev/null && pwd) || die "--bin: no folder $bin"
for p in mmm-synth mmm-mapper mmm-segment mmm-vocab mmm-cnnproto mmm-eval; do
    [ -x "$bin/$p" ] || die "$bin/$p was not built (cmake -S . -B build -G Ninja && ninja -C build)"
done
[ -f "$models/yolov3-tiny.weights" ] && [ -f "$models/yolov3-tiny.cfg" ] ||
    die "$models/yolov3-tiny.{cfg,weights} missing (tools/setup.sh)"
exec 9>"$out/.lock"
if command -v flock >/dev/null 2>&1; then
    flock -n 9 || die "another tools/bench_scale.sh is writing $out (lock $out/.lock)"
fi

# ---- the fixed chain (tools/bench_vpr.sh's synthetic flags) ------------------------------------
S_SYNTH=(--speed-mps 5 --fps 10 --jpeg 90) # 0.5 m a frame
MAPPER_FLAGS=(--detector yolo --model "$models")
CNNPROTO_CNN="model=$models,protos=1,context=0,grid=2"
EVAL_VPC=bow,mmm-bow,index,cnn,mmm-cnn
EVAL_CNN="model=$models,crops=2"
S_EVAL=(--start-every-m 100 --run-length-m 10 --nms-m 10 --correct-m 10 --topx 10,20,50,100,200)
EVAL_CONF="$out/eval_paper.conf"
printf 'hyp_spacing_m = 1\n' > "$EVAL_CONF"
STAGES=(synth_map synth_query mapper segment vocab cnnproto eval)

# free disk: about 100 kB a synthetic JPEG frame, two logs a length
need_mb=0
for km in ${lengths//,/ }; do
    need_mb=$(awk -v n="$need_mb" -v k="$km" 'BEGIN { printf "%d", n + (k * 2000 + 1) * 2 / 10 + 50 }')
done
free_mb=$(df -Pm "$out" | awk 'NR == 2 { print $4 }')
[ -z "$free_mb" ] || [ "$free_mb" -ge "$need_mb" ] ||
    die "about $need_mb MB needed for the logs in $out, $free_mb MB free"

rows="$out/rows.tsv" # km frames stage wall_s cpu_s rss_kb reused
: > "$rows"
cur_step=""
trap 'rc=$?; if [ $rc -ne 0 ] && [ -n "$cur_step" ]; then say "stopped during step: $cur_step"; fi' EXIT
trap 'say "interrupted"; exit 130' INT TERM

# "wall cpu rss_kb" from a /usr/bin/time -v file
time_fields() {
    awk -F': ' '
        /Elapsed \(wall clock\)/ { n = split($2, a, ":"); w = 0; for (i = 1; i <= n; i++) w = w * 60 + a[i] }
        /User time \(seconds\)/ { u = $2 } /System time \(seconds\)/ { s = $2 }
        /Maximum resident set size/ { m = $2 }
        END { printf "%.2f %.2f %d\n", w, u + s, m }' "$1"
}

# step KM FRAMES STAGE OUTPUT STDOUT CMD...: run CMD (stderr to DIR/STAGE.log) under
# /usr/bin/time -v (DIR/STAGE.time) and record it; --reuse keeps a finished step whose command
# is the same (OUTPUT.ok holds it)
step() {
    local km=$1 nfr=$2 stage=$3 outp=$4 sout=$5; shift 5
    local dir; dir=$(dirname "$outp")
    local tf="$dir/$stage.time" log="$dir/$stage.log" cmdline
    cmdline=$(printf '%q ' "$@")
    if [ "$reuse" = 1 ] && [ -e "$outp" ] && [ -f "$outp.ok" ] && [ -f "$tf" ] &&
       [ "$(cat "$outp.ok")" = "$cmdline" ]; then
        read -r w c m < <(time_fields "$tf")
        say "$km km $stage: reused (took $w s, CPU $c s, peak $((m / 1024)) MiB when made)"
        printf '%s\t%s\t%s\t%s\t%s\t%s\treused\n' "$km" "$nfr" "$stage" "$w" "$c" "$m" >> "$rows"
        return 0
    fi
    rm -f "$outp.ok"
    cur_step="$km km $stage (log: $log)"
    say "$km km $stage ..."
    local rc=0
    /usr/bin/time -v -o "$tf" "$@" > "$sout" 2> "$log" || rc=$?
    if [ "$rc" -ne 0 ]; then
        say "error: step '$km km $stage' failed (exit $rc); log: $log"
        tail -n 15 "$log" | sed 's/^/    /' >&2
        exit 1
    fi
    printf '%s\n' "$cmdline" > "$outp.ok"
    read -r w c m < <(time_fields "$tf")
    say "$km km $stage: $w s (CPU $c s, peak $((m / 1024)) MiB)"
    printf '%s\t%s\t%s\t%s\t%s\t%s\t\n' "$km" "$nfr" "$stage" "$w" "$c" "$m" >> "$rows"
    cur_step=""
}

load0=$(uptime | sed 's/.*load average: //')
t_start=$(date +%s)
say "start $(date '+%F %T'); load: $load0"
echo "# tools/bench_scale.sh: $(date '+%F %T'), $(nproc 2>/dev/null || echo '?') cores, git $(git -C "$here" rev-parse --short HEAD 2>/dev/null || echo '?')$(git -C "$here" diff --quiet 2>/dev/null || echo ' (+ uncommitted edits)')"
echo "# load at start: $load0"
echo "# lengths (km): $lengths; seed $seed, map season 0, query season $qseason; bin $bin; out $out"
echo "# synth ${S_SYNTH[*]} (0.5 m a frame); mapper ${MAPPER_FLAGS[*]/#$models/models}; cnnproto --cnn ${CNNPROTO_CNN/$models/models}"
echo "# eval --vpc $EVAL_VPC --cnn ${EVAL_CNN/$models/models} ${S_EVAL[*]} (hyp_spacing_m = 1)"

for km in ${lengths//,/ }; do
    nfr=$(awk -v k="$km" 'BEGIN { printf "%d", k * 2000 + 1 }')
    d="$out/km$km"
    mkdir -p "$d"
    step "$km" "$nfr" synth_map "$d/season0.lcmlog" "$d/synth_map.json" \
        "$bin/mmm-synth" --frames "$nfr" --season 0 --seed "$seed" "${S_SYNTH[@]}" -q \
        -o "$d/season0.lcmlog"
    step "$km" "$nfr" synth_query "$d/season$qseason.lcmlog" "$d/synth_query.json" \
        "$bin/mmm-synth" --frames "$nfr" --season "$qseason" --seed "$seed" "${S_SYNTH[@]}" -q \
        -o "$d/season$qseason.lcmlog"
    step "$km" "$nfr" mapper "$d/edges.lcmlog" "$d/mapper.json" \
        "$bin/mmm-mapper" --lcm-url "file://$d/season0.lcmlog?speed=0" \
        --out-url "file://$d/edges.lcmlog?mode=w" "${MAPPER_FLAGS[@]}"
    step "$km" "$nfr" segment "$d/map.mmmmap" "$d/segment.json" \
        "$bin/mmm-segment" --edges "$d/edges.lcmlog" --camera "$d/season0.lcmlog" \
        -o "$d/map.mmmmap" --report "$d/segments" --no-baselines
    step "$km" "$nfr" vocab "$d/map.vocab" "$d/vocab.json" \
        "$bin/mmm-vocab" --map "$d/map.mmmmap" --map-log "$d/season0.lcmlog" -o "$d/map.vocab"
    step "$km" "$nfr" cnnproto "$d/map_cnn.mmmmap" "$d/cnnproto.json" \
        "$bin/mmm-cnnproto" --map "$d/map.mmmmap" --map-log "$d/season0.lcmlog" \
        -o "$d/map_cnn.mmmmap" --cnn "$CNNPROTO_CNN"
    step "$km" "$nfr" eval "$d/eval.txt" "$d/eval.txt" \
        "$bin/mmm-eval" --map "$d/map_cnn.mmmmap" --map-log "$d/season0.lcmlog" \
        --query-log "$d/season$qseason.lcmlog" --vocab "$d/map.vocab" --vpc "$EVAL_VPC" \
        --cnn "$EVAL_CNN" --config "$EVAL_CONF" --report "$d/report" "${S_EVAL[@]}"
done

load1=$(uptime | sed 's/.*load average: //')
"$py" - "$rows" "$out" "$lengths" "$load0" "$load1" <<'PY'
import csv, json, math, os, sys
import matplotlib
matplotlib.use("Agg")
import matplotlib.pyplot as plt

rows_path, out, lengths, load0, load1 = sys.argv[1:6]
stages = ["synth_map", "synth_query", "mapper", "segment", "vocab", "cnnproto", "eval"]
kms = lengths.split(",")  # as given: the folder names are km<K>
km_f = {k: float(k) for k in kms}
rec = {}  # (km, stage) -> (wall, cpu, rss_kb, reused)
frames = {}
for l in open(rows_path):
    f = l.rstrip("\n").split("\t")
    km = f[0]
    frames[km] = int(f[1])
    rec[(km, f[2])] = (float(f[3]), float(f[4]), int(f[5]), f[6] == "reused")

def slope(xs, ys):
    pts = [(math.log(x), math.log(y)) for x, y in zip(xs, ys) if x > 0 and y > 0]
    if len(pts) < 2:
        return None
    mx = sum(p[0] for p in pts) / len(pts); my = sum(p[1] for p in pts) / len(pts)
    sxx = sum((p[0] - mx) ** 2 for p in pts)
    return sum((p[0] - mx) * (p[1] - my) for p in pts) / sxx if sxx > 0 else None

def st(v):
    return "n/a" if v is None else "%.2f" % v

print()
print("# cost per stage (wall s / CPU s / peak RSS MiB; * = reused from an earlier run)")
hdr = "%-12s" % "stage" + "".join("  %24s" % ("%s km (%d fr)" % (k, frames.get(k, 0))) for k in kms)
print(hdr + "  %11s %10s %10s" % ("slope_wall", "slope_cpu", "slope_rss"))
sl = {}
for s in stages:
    cells, xs, yw, yc, yr = [], [], [], [], []
    for k in kms:
        r = rec.get((k, s))
        if r is None:
            cells.append("  %24s" % "-")
            continue
        cells.append("  %24s" % ("%.1f / %.1f / %.0f%s" % (r[0], r[1], r[2] / 1024, "*" if r[3] else "")))
        xs.append(km_f[k]); yw.append(r[0]); yc.append(r[1]); yr.append(r[2])
    sw, sc, sr = slope(xs, yw), slope(xs, yc), slope(xs, yr)
    sl[s] = (sw, sr, sc)
    print("%-12s" % s + "".join(cells) + "  %11s %10s %10s" % (st(sw), st(sc), st(sr)))
tot, totc = [], []
for k in kms:
    w = [rec[(k, s)][0] for s in stages if (k, s) in rec]
    c = [rec[(k, s)][1] for s in stages if (k, s) in rec]
    tot.append(sum(w) if len(w) == len(stages) else None)
    totc.append(sum(c) if len(c) == len(stages) else None)
print("%-12s" % "chain" + "".join("  %24s" % ("-" if t is None else "%.1f s = %.1f min" % (t, t / 60))
                                  for t in tot) +
      "  %11s %10s" % (st(slope([km_f[k] for k, t in zip(kms, tot) if t], [t for t in tot if t])),
                       st(slope([km_f[k] for k, t in zip(kms, totc) if t], [t for t in totc if t]))))
peak = max((r[2] for r in rec.values()), default=0)
print("# peak RSS of any program: %.0f MiB (goal <= 2048)" % (peak / 1024))
print("# slope: least-squares slope of log(cost) against log(route length) over the lengths "
      "measured (goal <= 1.1); load at start %s, at end %s" % (load0, load1))

# per-query times of the classifiers (mmm-eval)
cls_rows = []
print()
print("# classifiers: ms/query (wall) and cpu_ms/q per scored query frame, mmm-eval at each length")
print("%-10s" % "method" + "".join("  %22s" % ("%s km" % k) for k in kms) + "  %11s" % "slope_cpu")
names, per = [], {}
for k in kms:
    p = os.path.join(out, "km" + k, "report", "eval.json")
    try:
        d = json.load(open(p))
    except (OSError, ValueError):
        continue
    for m in d.get("methods", []):
        n = m["method"]
        if n not in names:
            names.append(n)
        per[(k, n)] = (m.get("ms_per_query", 0), m.get("cpu_ms_per_query", 0), m.get("accuracy", [None])[0])
        cls_rows.append([k, frames.get(k, ""), n, m.get("ms_per_query"), m.get("cpu_ms_per_query"),
                         m.get("runs_used"), (m.get("accuracy") or [None])[0]])
for n in names:
    xs = [k for k in kms if (k, n) in per]
    print("%-10s" % n + "".join("  %22s" % ("%.2f / %.2f" % per[(k, n)][:2] if (k, n) in per else "-")
                                for k in kms) +
          "  %11s" % st(slope([km_f[k] for k in xs], [per[(k, n)][1] for k in xs])))
with open(os.path.join(out, "classifiers.csv"), "w", newline="") as f:
    w = csv.writer(f)
    w.writerow(["km", "frames", "method", "ms_per_query", "cpu_ms_per_query", "runs_used", "top10"])
    w.writerows(cls_rows)
with open(os.path.join(out, "scale.csv"), "w", newline="") as f:
    w = csv.writer(f)
    w.writerow(["km", "frames", "stage", "wall_s", "cpu_s", "peak_rss_kb", "reused",
                "slope_wall", "slope_rss", "slope_cpu"])
    for k in kms:
        for s in stages:
            r = rec.get((k, s))
            if r:
                w.writerow([k, frames[k], s, r[0], r[1], r[2], int(r[3]),
                            "" if sl[s][0] is None else "%.3f" % sl[s][0],
                            "" if sl[s][1] is None else "%.3f" % sl[s][1],
                            "" if sl[s][2] is None else "%.3f" % sl[s][2]])

fig, ax = plt.subplots(1, 2, figsize=(12, 5))
for s in stages:
    ks = [k for k in kms if (k, s) in rec]
    if not ks:
        continue
    sw, sr, sc = sl[s]
    xs = [km_f[k] for k in ks]
    ax[0].loglog(xs, [rec[(k, s)][0] for k in ks], "o-",
                 label="%s (slope %s; CPU %s)" % (s, st(sw), st(sc)))
    ax[1].loglog(xs, [rec[(k, s)][2] / 1024 for k in ks], "o-", label="%s (slope %s)" % (s, st(sr)))
kc = [k for k, t in zip(kms, tot) if t]
if kc:  # the whole chain, and a guide of slope 1 through its first point
    xs, ys = [km_f[k] for k in kc], [t for t in tot if t]
    ax[0].loglog(xs, ys, "ks-", label="whole chain (slope %s)" % st(slope(xs, ys)))
    if len(xs) >= 2:
        ax[0].loglog([xs[0], xs[-1]], [ys[0], ys[0] * xs[-1] / xs[0]], "k:", label="slope 1")
ax[0].set_xlabel("route length (km)"); ax[0].set_ylabel("wall time (s)")
ax[1].set_xlabel("route length (km)"); ax[1].set_ylabel("peak RSS (MiB)")
ax[0].set_title("time per stage"); ax[1].set_title("peak RSS per stage")
for a in ax:
    a.grid(True, which="both", alpha=0.3)
    a.legend(fontsize=8)
fig.suptitle("bench_scale: synthetic chain, cost against route length (load %s -> %s)" % (load0, load1),
             fontsize=9)
fig.tight_layout()
fig.savefig(os.path.join(out, "scale.png"), dpi=100)
print()
print("# wrote %s/scale.csv, classifiers.csv, scale.png" % out)
PY
t_end=$(date +%s)
echo "# total wall time of this run: $((t_end - t_start)) s"
echo "# load at end: $load1"
say "done in $((t_end - t_start)) s; load: $(uptime | sed 's/.*load average: //')"
exit 0
}
