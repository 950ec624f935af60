#!/usr/bin/env bash
# Soak: N synthetic frames through one mmm-mapper process at a real-time rate, printing its
# peak (VmHWM) and current (VmRSS) memory and its counters every E frames, then checking that
# no frame was lost without being counted.
#   tools/soak.sh [--frames N] [--rate HZ] [--transport file|udpm] [--every E] [--chunk C]
#                 [--build DIR] [--width W --height H] [--jpeg Q] [--set KEY=VALUE ...]
#                 [--detector none|yolo] [--model DIR] [--threads 0|1|2]
# Defaults: 100000 frames at 30 Hz (33 333 us apart), every 10000, chunks of 2000 frames,
# build/, 320x240 MJPEG quality 70, detector none, OpenCV sequential (--threads 0);
# --detector yolo --threads 2 soaks the two-thread pipeline (model: models/).
# --rate 0: frames carry 30 Hz timestamps but are read as fast as the mapper can (speed=0).
# How: mmm-synth writes the stream in chunks (advancing --start-utime) that are appended to one
# regular log file, which mmm-mapper reads as 'file://LOG?speed=1' (LCM's file provider paces
# events by their timestamps). The appender keeps 1-2 chunks ahead of the reader and punches
# holes (fallocate) behind the reader's file offset, so the disk holds a few chunks only.
# Not a FIFO: LCM 1.3.1's log reader peeks the next event's magic and seeks back 4 bytes,
# which fails on a pipe and silently loses every second event (POSE, BOXES).
# --transport udpm: the mapper runs live on udpm inside a private network namespace
# (unshare -n) and each chunk is played in real time by 'lcm-logplayer -s 1'; there the
# mapper's drop-oldest queue is in play, and kernel UDP drops show as unaccounted frames.
# Exit 1 when the mapper fails, a frame or pose is unaccounted, or VmHWM grows > 2 % after the
# first report; 2 on a usage error.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
frames=100000; rate=30; every=10000; chunk=2000; build="$here/build"; w=320; h=240; jpeg=70
detector=none; model="$here/models"; threads=0
sets=()
usage() { awk 'NR > 1 && /^#/ {sub(/^# ?/, ""); print; next} NR > 1 {exit}' "$0"; }
args=("$@"); transport=file
die() { echo "mmm-soak: error: $*" >&2; exit 1; }
while [ $# -gt 0 ]; do
    case "$1" in
        --frames) frames=$2; shift ;;
        --rate) rate=$2; shift ;;
        --transport) transport=$2; shift ;;
        --every) every=$2; shift ;;
        --chunk) chunk=$2; shift ;;
        --build) build=$2; shift ;;
        --width) w=$2; shift ;;
        --height) h=$2; shift ;;
        --jpeg) jpeg=$2; shift ;;
        --set) sets+=(--set "$2"); shift ;;
        --detector) detector=$2; shift ;;
        --model) model=$2; shift ;;
        --threads) threads=$2; shift ;;
        -h|--help) usage; exit 0 ;;
        *) usage >&2; exit 2 ;;
    esac
    shift
done
case "$detector" in none|yolo) ;; *) echo "mmm-soak: error: --detector none|yolo" >&2; exit 2 ;; esac
for v in "$frames" "$rate" "$every" "$chunk" "$w" "$h" "$jpeg" "$threads"; do
    [[ "$v" =~ ^[0-9]+$ ]] || { echo "mmm-soak: error: '$v' is not a whole number" >&2; exit 2; }
done
[ "$frames" -gt 0 ] && [ "$every" -gt 0 ] && [ "$chunk" -gt 0 ] && [ "$rate" -le 1000 ] ||
    { echo "mmm-soak: error: frames, every, chunk must be > 0 and rate <= 1000" >&2; exit 2; }
bin="$build/bin"
for p in mmm-synth mmm-mapper; do
    [ -x "$bin/$p" ] || die "$bin/$p not built"
done
case "$transport" in
    file) command -v fallocate >/dev/null || die "fallocate (util-linux) not found" ;;
    udpm)
        [ "$rate" -gt 0 ] || { echo "mmm-soak: error: --transport udpm needs --rate > 0" >&2; exit 2; }
        command -v lcm-logplayer >/dev/null || die "lcm-logplayer not found"
        if [ -z "${MMM_SOAK_NETNS:-}" ]; then   # multicast only inside a private namespace
            exec unshare -n env MMM_SOAK_NETNS=1 bash "$0" "${args[@]}"
        fi
        ip link set lo up && ip route add 224.0.0.0/4 dev lo || die "cannot set up the namespace's loopback"
        ;;
    *) echo "mmm-soak: error: --transport file|udpm" >&2; exit 2 ;;
esac
[ -x /usr/bin/time ] || die "/usr/bin/time (GNU time) not found"

hz=$rate; speed=1
if [ "$rate" -eq 0 ]; then hz=30; speed=0; fi
tmp=$(mktemp -d); log="$tmp/stream.lcmlog"; : > "$log"
time_pid=""; mapper_pid=""; gpid=""; fpid=""
cleanup() {
    [ -n "$gpid" ] && kill "$gpid" 2>/dev/null
    if [ -n "$fpid" ]; then
        kill $(cat "/proc/$fpid/task/$fpid/children" 2>/dev/null) "$fpid" 2>/dev/null
    fi
    [ -n "$mapper_pid" ] && kill "$mapper_pid" 2>/dev/null
    [ -n "$time_pid" ] && wait "$time_pid" 2>/dev/null
    rm -rf "$tmp"
}
trap cleanup EXIT
trap 'exit 130' INT TERM

t0=1704067200000000
nchunks=$(( (frames + chunk - 1) / chunk ))
chunk_n() { local n=$(( frames - $1 * chunk )); [ "$n" -gt "$chunk" ] && n=$chunk; echo "$n"; }
# chunk k starts k*chunk frame periods after t0 (mmm-synth spaces frames by llround(1e6/fps))
gen() {
    nice -n 10 "$bin/mmm-synth" -q -n "$(chunk_n "$1")" -k 0 -s $(( $1 % 7 + 1 )) --fps "$hz" \
        --width "$w" --height "$h" --jpeg "$jpeg" \
        --start-utime $(( t0 + $1 * chunk * 1000000 / hz )) -o "$tmp/c$1.lcmlog" >/dev/null
}
ends=()      # ends[k]: byte offset of the end of chunk k in the stream log
appended=0   # chunks appended so far
append() {
    cat "$tmp/c$1.lcmlog" >> "$log"; rm -f "$tmp/c$1.lcmlog"
    ends[$1]=$(stat -c %s "$log"); appended=$(( $1 + 1 ))
}
url="udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304"
gen 0
if [ "$transport" = file ]; then
    append 0
    if [ "$nchunks" -gt 1 ]; then gen 1; append 1; fi
    in_url="file://$log?speed=$speed"
else
    in_url=$url
fi
# udpm feeder: play chunk k in real time while chunk k+1 is generated
feed_udpm() {
    local k=0 g=""
    while [ "$k" -lt "$nchunks" ]; do
        g=""
        if [ $((k + 1)) -lt "$nchunks" ]; then gen $((k + 1)) & g=$!; fi
        lcm-logplayer -s 1 -l "$url" "$tmp/c$k.lcmlog" > /dev/null || return 1
        rm -f "$tmp/c$k.lcmlog"
        [ -z "$g" ] || wait "$g" || return 1
        k=$((k + 1))
    done
}

echo "mmm-soak: $frames frames ${w}x${h} MJPEG q$jpeg, $transport, rate $rate Hz (speed=$speed," \
     "timestamps $hz Hz), chunks of $chunk, detector $detector, --threads $threads; $(nproc) cores," \
     "load $(cut -d' ' -f1-3 /proc/loadavg)"
/usr/bin/time -f '%M %e %U %S' -o "$tmp/time.txt" \
    "$bin/mmm-mapper" --lcm-url "$in_url" --out-url "file:///dev/null?mode=w" \
    --detector "$detector" --model "$model" --threads "$threads" ${sets[@]+"${sets[@]}"} > "$tmp/summary.json" 2> "$tmp/mapper.err" &
time_pid=$!
for _ in $(seq 100); do
    mapper_pid=$(cat "/proc/$time_pid/task/$time_pid/children" 2>/dev/null | awk '{print $1}')
    [ -n "$mapper_pid" ] && break
    sleep 0.05
done
[ -n "$mapper_pid" ] || die "mmm-mapper did not start"
log_fd=""
for _ in $(seq 100); do
    [ "$transport" = udpm ] && break
    for f in /proc/"$mapper_pid"/fd/*; do
        [ "$(readlink "$f" 2>/dev/null)" = "$log" ] && { log_fd=${f##*/}; break; }
    done
    [ -n "$log_fd" ] && break
    sleep 0.05
done
if [ "$transport" = file ]; then
    [ -n "$log_fd" ] || die "mmm-mapper did not open $log"
else
    # subscribed once its receive socket is bound to port 7667 (0x1DF3)
    for _ in $(seq 200); do grep -q ':1DF3 ' /proc/net/udp && break; sleep 0.05; done
    grep -q ':1DF3 ' /proc/net/udp || die "mmm-mapper did not bind its udpm socket"
    sleep 0.2
    feed_udpm & fpid=$!
fi
feed_rc=0

kb() { awk -v k="$1:" '$1 == k {print $2}' "/proc/$mapper_pid/status" 2>/dev/null; }
cpu_s() { awk '{printf "%.1f", ($14 + $15) / 100}' "/proc/$mapper_pid/stat" 2>/dev/null; }
# last progress line: "mmm-mapper: X frames in, Y processed, Z dropped, T tracks"
progress() { tail -n 20 "$tmp/mapper.err" | grep ' frames in, ' | tail -n 1 | tr -d ','; }
fmt='%9s %9s %8s %8s %9s %9s %8s %7s %8s %7s\n'
printf "$fmt" frames frames_in wall_s ideal_s VmHWM_kB VmRSS_kB dropped tracks cpu_s disk_MB
start=$(date +%s.%N); mark=$every; punched=0; first_hwm=""; last_hwm=""
while kill -0 "$mapper_pid" 2>/dev/null; do
    sleep 1
    if [ -n "$fpid" ] && ! kill -0 "$fpid" 2>/dev/null; then
        wait "$fpid" || feed_rc=$?
        fpid=""; sleep 2; kill -INT "$mapper_pid"   # live mapper: stop it once drained
    fi
    [ "$transport" = udpm ] && pos=0 || \
    pos=$(awk '$1 == "pos:" {print $2}' "/proc/$mapper_pid/fdinfo/$log_fd" 2>/dev/null) || true
    [ -n "$pos" ] || continue
    # stay ahead of the reader: generate the next chunk whenever fewer than two whole chunks
    # lie beyond the one it reads; append it when it is complete
    if [ -n "$gpid" ] && ! kill -0 "$gpid" 2>/dev/null; then
        wait "$gpid" || die "mmm-synth failed on chunk $appended"
        gpid=""; append "$appended"
    fi
    if [ "$transport" = file ] && [ -z "$gpid" ] && [ "$appended" -lt "$nchunks" ] &&
       { [ "$appended" -lt 3 ] || [ "$pos" -gt "${ends[$((appended - 3))]}" ]; }; then
        gen "$appended" & gpid=$!
    fi
    # free the blocks the reader has passed (1 MiB behind its offset, whole 4 KiB blocks)
    hole=$(( (pos - 1048576) / 4096 * 4096 ))
    if [ "$transport" = file ] && [ "$hole" -gt $(( punched + 16777216 )) ]; then
        fallocate -p -o "$punched" -l $(( hole - punched )) "$log"; punched=$hole
    fi
    read -r _ fin _ _ done _ drop _ trk _ <<< "$(progress)" || true
    [ -n "${done:-}" ] || continue
    hwm=$(kb VmHWM) || true; [ -n "$hwm" ] && last_hwm=$hwm
    if [ "$done" -ge "$mark" ]; then
        rss=$(kb VmRSS) || true; now=$(date +%s.%N)
        printf "$fmt" "$done" "$fin" "$(awk -v a="$start" -v b="$now" 'BEGIN{printf "%.0f", b - a}')" \
            "$(awk -v n="$done" -v r="$rate" 'BEGIN{if (r > 0) printf "%.0f", n / r; else print "-"}')" \
            "$hwm" "$rss" "$drop" "$trk" "$(cpu_s)" "$(du -sm "$tmp" | cut -f1)"
        [ -z "$first_hwm" ] && first_hwm=$hwm
        while [ "$mark" -le "$done" ]; do mark=$(( mark + every )); done
    fi
done
rc=0; wait "$time_pid" || rc=$?
time_pid=""; mapper_pid=""
end=$(date +%s.%N)
read -r maxrss mwall musr msys < "$tmp/time.txt" || true
[ "$rc" -eq 0 ] || { echo "mmm-soak: mmm-mapper exited $rc:" >&2; tail -n 5 "$tmp/mapper.err" >&2; }
[ "$feed_rc" -eq 0 ] || { echo "mmm-soak: error: the udpm feeder failed ($feed_rc)" >&2; rc=1; }
[ "$transport" = udpm ] || [ "$appended" -eq "$nchunks" ] || { echo "mmm-soak: error: the reader reached the end before chunk $appended was appended" >&2; rc=1; }
grep -v ' frames in, ' "$tmp/mapper.err" | head -n 20 >&2 || true
if [ "$transport" = udpm ]; then
    awk '$1 == "Udp:" && !h {split($0, n); h = 1; next}
         $1 == "Udp:" {for (i = 2; i <= NF; i++) if (n[i] ~ /Errors/) printf "%s=%s ", n[i], $i; print ""}' \
        /proc/net/snmp | sed 's/^/kernel UDP (namespace): /'
fi
wall=$(awk -v a="$start" -v b="$end" 'BEGIN{printf "%.1f", b - a}')
python3 - "$tmp/summary.json" "$frames" "$rate" "$wall" "${maxrss:-0}" "${musr:-0}" "${msys:-0}" \
    "${first_hwm:-0}" "${last_hwm:-0}" <<'PY' || rc=1
import json, sys
s = json.loads(open(sys.argv[1]).read().strip().splitlines()[-1]); c = s["counters"]
n, rate, wall = int(sys.argv[2]), int(sys.argv[3]), float(sys.argv[4])
maxrss, cpu = int(sys.argv[5]), float(sys.argv[6]) + float(sys.argv[7])
first_hwm, last_hwm = int(sys.argv[8]), int(sys.argv[9])
print("%9d %9d %8.0f %8s %9d %9s %8d %7d %8.1f   (end: VmHWM of the last sample; exit)"
      % (c["frames_processed"], c["frames_in"], wall, "%.0f" % (n / rate) if rate else "-",
         last_hwm, "-", c["dropped_queue"], c["tracks_live"], cpu))
print("GNU time: max RSS %d kB (getrusage ru_maxrss at exit)" % maxrss)
drops = ["dropped_queue", "rejected_oversize", "bad_decode", "bad_pixfmt", "bad_message"]
print("counters: " + " ".join("%s=%d" % (k, c[k]) for k in
      ["frames_in", "frames_processed"] + drops + ["backend_error", "utime_backwards",
       "size_change", "poses_in", "pose_missing", "bad_pose", "publish_fail", "tracks_born"]))
print("mapper: %.2f ms/frame in its stages (%s), %.2f ms CPU/frame, %.1f frames/s wall"
      % (s["ms"]["total"], ", ".join("%s %.2f" % kv for kv in s["ms"].items() if kv[0] != "total"),
         1000.0 * cpu / max(c["frames_processed"], 1), c["frames_processed"] / wall))
ok = True
if rate:
    lag = wall - n / rate
    keeps = s["ms"]["total"] < 1000.0 / rate and lag < max(5.0, 0.01 * n / rate)
    print("real time: %d frames at %d Hz ideally take %.0f s; wall %.1f s (%+.1f s); keeps up: %s"
          % (n, rate, n / rate, wall, lag, "yes" if keeps else "NO"))
acc = c["frames_processed"] + sum(c[k] for k in drops) + c["backend_error"]
unacc = (n - c["frames_in"]) + (c["frames_in"] - acc)
print("drops: frames sent %d, received %d, processed %d, counted drops %d, unaccounted %d"
      % (n, c["frames_in"], c["frames_processed"], acc - c["frames_processed"], unacc))
if c["frames_in"] != n or acc != c["frames_in"]:
    ok = False; print("FAIL: unaccounted frames")
if c["poses_in"] != n:
    ok = False; print("FAIL: %d POSE messages sent, %d received" % (n, c["poses_in"]))
if first_hwm and last_hwm > first_hwm * 1.02:
    ok = False; print("FAIL: VmHWM grew %.2f %% after the first report" % (100.0 * (last_hwm / first_hwm - 1)))
elif first_hwm:
    print("peak RSS: VmHWM %d kB at the first report, %d kB at the last sample (%+.2f %%): flat"
          % (first_hwm, last_hwm, 100.0 * (last_hwm / first_hwm - 1)))
print("result: " + ("PASS" if ok else "FAIL"))
sys.exit(0 if ok else 1)
PY
exit $rc
