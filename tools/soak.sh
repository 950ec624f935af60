#!/usr/bin/env bash
# Soak: N synthetic frames through one mmm-mapper process, printing its peak and current RSS
# every E frames, then the drop counters (zero unaccounted drops required).
#   tools/soak.sh [--frames N] [--every E] [--chunk C] [--build DIR] [--width W --height H]
#                 [--set KEY=VALUE ...]
# Defaults: 100000 frames, every 10000, chunks of 2000 frames, build/, 320x240 MJPEG.
# mmm-synth writes chunk k (--start-utime advancing) while chunk k-1 streams into a FIFO
# that mmm-mapper reads as 'file://FIFO?speed=0' (as fast as it can, not real time), so the
# disk holds at most two chunks. Exit 1 when the mapper fails or drops are unaccounted.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
frames=100000; every=10000; chunk=2000; build="$here/build"; w=320; h=240; sets=()
while [ $# -gt 0 ]; do
    case "$1" in
        --frames) frames=$2; shift ;;
        --every) every=$2; shift ;;
        --chunk) chunk=$2; shift ;;
        --build) build=$2; shift ;;
        --width) w=$2; shift ;;
        --height) h=$2; shift ;;
        --set) sets+=(--set "$2"); shift ;;
        -h|--help) sed -n '2,10p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "usage: tools/soak.sh [--frames N] [--every E] [--chunk C] [--build DIR]" >&2; exit 2 ;;
    esac
    shift
done
bin="$build/bin"
for p in mmm-synth mmm-mapper; do
    [ -x "$bin/$p" ] || { echo "mmm-soak: error: $bin/$p not built" >&2; exit 1; }
done
[ $((every % chunk)) -eq 0 ] || { echo "mmm-soak: error: --every must be a multiple of --chunk" >&2; exit 2; }
tmp=$(mktemp -d); fifo="$tmp/in.fifo"; mkfifo "$fifo"
mapper_pid=""
cleanup() { [ -n "$mapper_pid" ] && kill "$mapper_pid" 2>/dev/null; rm -rf "$tmp"; }
trap cleanup EXIT
"$bin/mmm-mapper" --lcm-url "file://$fifo?speed=0" --out-url "file:///dev/null?mode=w" \
    --detector none --threads 0 -q "${sets[@]}" > "$tmp/summary.json" 2> "$tmp/mapper.err" &
mapper_pid=$!
exec 3> "$fifo"   # keep the FIFO open across chunks
t0=1704067200000000; dt=100000   # 10 Hz
kb() { sed -n "s/^$1:[[:space:]]*\([0-9]*\) kB/\1/p" "/proc/$mapper_pid/status"; }
printf '%10s %12s %12s %10s\n' frames VmHWM_kB VmRSS_kB wall_s
start=$(date +%s)
k=0; sent=0
gen() { "$bin/mmm-synth" -q -n "$chunk" -k 0 -s $(( $1 % 7 + 1 )) --width "$w" --height "$h" --jpeg 70 \
        --start-utime $(( t0 + $1 * chunk * dt )) -o "$tmp/c$1.lcmlog" >/dev/null; }
gen 0
while [ "$sent" -lt "$frames" ]; do
    next=$((k + 1))
    if [ $((sent + chunk)) -lt "$frames" ]; then gen "$next" & gpid=$!; else gpid=""; fi
    cat "$tmp/c$k.lcmlog" >&3
    rm -f "$tmp/c$k.lcmlog"
    sent=$((sent + chunk))
    if [ $((sent % every)) -eq 0 ] || [ "$sent" -ge "$frames" ]; then
        printf '%10d %12s %12s %10d\n' "$sent" "$(kb VmHWM)" "$(kb VmRSS)" $(( $(date +%s) - start ))
    fi
    [ -n "$gpid" ] && wait "$gpid"
    k=$next
done
exec 3>&-
rc=0; wait "$mapper_pid" || rc=$?
mapper_pid=""
echo "mapper exit $rc, $(( $(date +%s) - start )) s"
python3 - "$tmp/summary.json" "$frames" <<'PY' || rc=1
import json, sys
s = json.loads(open(sys.argv[1]).read().strip().splitlines()[-1]); c = s["counters"]; n = int(sys.argv[2])
drops = ["dropped_queue", "rejected_oversize", "bad_decode", "bad_pixfmt", "bad_message"]
print("counters: frames_in=%d frames_processed=%d " % (c["frames_in"], c["frames_processed"]) +
      " ".join("%s=%d" % (k, c[k]) for k in drops + ["utime_backwards", "pose_missing", "backend_error"]))
acc = c["frames_processed"] + sum(c[k] for k in drops) + c["backend_error"]
print("frames sent %d, frames_in %d, processed + counted drops %d, unaccounted %d"
      % (n, c["frames_in"], acc, c["frames_in"] - acc))
sys.exit(0 if c["frames_in"] == n and acc == c["frames_in"] else 1)
PY
exit $rc
