#!/usr/bin/env bash
# ctest test_spy: tools/mmm-spy shows the mmm channels decoded, headless.
# In a private network namespace (unshare -n, loopback multicast) and under Xvfb: mmm-spy
# watches a udpm bus on which lcm-logplayer -s 1 plays a small synthetic run (CAMERA, POSE,
# POSE_GT, BOXES_GT) and mmm-mapper, live, publishes MMM_EDGES and MMM_STATUS; lcm-logger
# records the same bus. After the playback, xdotool double-clicks the CAMERA, MMM_EDGES and
# MMM_STATUS rows of lcm-spy's channel table, which opens a viewer of each channel's last
# message, decoded field by field, and the viewers are tiled beside the table. Then a
# screenshot of the screen ($MMM_TEST_TMP/mmm_spy.png, to look at), and the checks, each of
# which can fail:
#  - lcm-spy started with our jar (its "Found N LCM types" line; N >= the 12 mmm types),
#    its window and the three viewer windows are on the screen, the screenshot is not blank;
#  - the recorded bus decodes with lcm-spy's own type lookup (lcm.spy.LCMTypeDatabase over
#    the same class path, tests/MmmLogDecode.java): MMM_EDGES, MMM_STATUS and CAMERA each have
#    the mmm type, every event decodes, CAMERA all frames played, MMM_EDGES one per frame the
#    mapper published;
#  - without our jar the same lookup finds no type for them (the check is not vacuous).
# Env (set by ctest): MMM_BIN_DIR, MMM_TEST_TMP, MMM_MSG_JAR, LCM_JAR, MMM_SPY_CLASSES.
set -uo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
skip() { echo "skip: $*"; exit 77; }
fail() { echo "FAIL: $*"; exit 1; }
bin=${MMM_BIN_DIR:-$here/build/bin}
tmp=${MMM_TEST_TMP:-$here/build/tests/tmp_spy}
jar=${MMM_MSG_JAR:-}
lcm_jar=${LCM_JAR:-/usr/share/java/lcm.jar}
cls=${MMM_SPY_CLASSES:-$here/build/tests/java}

[ -n "$jar" ] && [ -f "$jar" ] ||
    skip "no mmm_msg.jar: cmake found no JDK or no liblcm-java (tools/setup.sh installs them)"
[ -f "$cls/MmmLogDecode.class" ] || fail "$cls/MmmLogDecode.class not built"
for c in java Xvfb xdotool import identify xwininfo unshare ip lcm-logplayer lcm-logger; do
    command -v "$c" >/dev/null 2>&1 || skip "$c not installed (tools/setup.sh installs it)"
done
unshare -n sh -c 'ip link set lo up && ip route add 224.0.0.0/4 dev lo' >/dev/null 2>&1 ||
    skip "unshare -n is not permitted here (needs root or user namespaces)"

rm -rf "$tmp"; mkdir -p "$tmp"
frames=40
"$bin/mmm-synth" --frames "$frames" --width 320 --height 240 --fps 10 --speed-mps 1 \
    --jpeg 85 --seed 2 -q -o "$tmp/in.lcmlog" > /dev/null || fail "mmm-synth failed"

cat > "$tmp/bus.sh" <<EOF
set -u
ip link set lo up || exit 1
ip route add 224.0.0.0/4 dev lo || exit 1
URL='udpm://239.255.76.67:7667?ttl=0&recv_buf_size=4194304'
pids=""
trap 'for p in \$pids; do kill \$p 2>/dev/null; done' EXIT
Xvfb -displayfd 3 -screen 0 2100x1200x24 -nolisten tcp 3> '$tmp/display' 2> '$tmp/xvfb.err' &
XVFB=\$!; pids="\$pids \$XVFB"
for i in \$(seq 100); do [ -s '$tmp/display' ] && break; sleep 0.1; done
[ -s '$tmp/display' ] || { echo "Xvfb did not start" >&2; exit 1; }
export DISPLAY=:\$(cat '$tmp/display')
for i in \$(seq 100); do xwininfo -root > /dev/null 2>&1 && break; sleep 0.1; done
xwininfo -root > /dev/null 2>&1 || { echo "Xvfb on \$DISPLAY does not answer" >&2; exit 1; }
lcm-logger -f --lcm-url="\$URL" '$tmp/bus.lcmlog' > /dev/null 2>&1 &
LOGGER=\$!; pids="\$pids \$LOGGER"
'$here/tools/mmm-spy' --lcm-url "\$URL" --jar '$jar' --lcm-jar '$lcm_jar' > '$tmp/spy.out' 2>&1 &
SPY=\$!; pids="\$pids \$SPY"
'$bin/mmm-mapper' --lcm-url "\$URL" --lcm-queue 100000 --detector lcm --boxes-channel BOXES_GT \
    -q > '$tmp/mapper.json' &
MAPPER=\$!; pids="\$pids \$MAPPER"
up=0
for i in \$(seq 600); do # java starts slowly on a loaded machine: up to 60 s
    xwininfo -root -tree 2>/dev/null | grep -q '"LCM Spy' && { up=1; break; }; sleep 0.1
done
kill -0 \$XVFB 2>/dev/null || { echo "Xvfb (\$DISPLAY) exited while lcm-spy started" >&2; exit 1; }
[ \$up = 1 ] || { echo "the lcm-spy window did not appear within 60 s" >&2; exit 1; }
sleep 1
lcm-logplayer -s 1 --lcm-url="\$URL" '$tmp/in.lcmlog' > /dev/null || exit 1
sleep 2.5
# open the viewers of CAMERA, MMM_EDGES and MMM_STATUS (rows 2-4 of the channel table, which
# lcm-spy sorts by name; JTable rows are 16 px under the header) and tile them
W=\$(xdotool search --name '^LCM Spy' | head -n1)
[ -n "\$W" ] || { echo "no lcm-spy window" >&2; exit 1; }
xdotool windowmove \$W 0 0 windowsize \$W 800 600
sleep 0.5
open_row() { # row channel x y w h: double-click the row, wait for the viewer (it opens at
    # (0, 0), over the table, and slowly on a loaded machine), move it beside the table
    xdotool mousemove --window \$W 60 \$((27 + 16 * \$1)) click --repeat 2 --delay 80 1
    local v="" i
    for i in \$(seq 200); do
        v=\$(xdotool search --name "^\$2\$" 2>/dev/null | head -n1)
        [ -n "\$v" ] && break; sleep 0.1
    done
    [ -n "\$v" ] || { echo "no viewer window for \$2 after its double-click" >&2; return 1; }
    sleep 0.5
    xdotool windowmove \$v \$3 \$4 windowsize \$v \$5 \$6
    sleep 0.5
}
open_row 1 CAMERA 0 600 800 600 || exit 1
open_row 2 MMM_EDGES 800 0 650 1200 || exit 1
open_row 3 MMM_STATUS 1450 0 650 1200 || exit 1
sleep 1.5
xwininfo -root -tree > '$tmp/windows.txt' 2>&1
import -window root '$tmp/mmm_spy.png' || exit 1
kill -INT \$MAPPER; wait \$MAPPER; RC=\$?
sleep 0.5
kill -INT \$LOGGER; wait \$LOGGER
exit \$RC
EOF
unshare -n bash "$tmp/bus.sh" || fail "the udpm run failed (see $tmp: xvfb.err, spy.out)"

# lcm-spy itself
grep -q 'Found [0-9]* LCM types' "$tmp/spy.out" || fail "lcm-spy did not start: $(head -c 600 "$tmp/spy.out")"
ntypes=$(sed -n 's/.*Found \([0-9]*\) LCM types.*/\1/p' "$tmp/spy.out" | head -n1)
[ "$ntypes" -ge 12 ] || fail "lcm-spy found $ntypes LCM types, the mmm jar has 12"
grep -q '"LCM Spy' "$tmp/windows.txt" || fail "no lcm-spy window on the screen: $(cat "$tmp/windows.txt")"
for ch in CAMERA MMM_EDGES MMM_STATUS; do # the viewers the double-clicks opened
    grep -q "\"$ch\": (" "$tmp/windows.txt" || fail "no lcm-spy viewer window for $ch (windows: $(grep -o '"[^"]*": (' "$tmp/windows.txt" | tr '\n' ' '))"
done
[ -s "$tmp/mmm_spy.png" ] || fail "no screenshot"
sd=$(identify -format '%[fx:standard_deviation]' "$tmp/mmm_spy.png")
awk -v s="$sd" 'BEGIN { exit !(s > 0.02) }' || fail "the screenshot is blank (sd $sd)"
echo "lcm-spy: $ntypes LCM types; screenshot $tmp/mmm_spy.png (sd $sd)"

# the recorded bus, decoded by lcm-spy's own type lookup
cp_all="$jar:$lcm_jar:$cls"
[ -f /usr/share/java/jchart2d.jar ] && cp_all="$cp_all:/usr/share/java/jchart2d.jar"
java -cp "$cp_all" MmmLogDecode "$tmp/bus.lcmlog" > "$tmp/decode.txt" 2> "$tmp/decode.err" ||
    fail "MmmLogDecode failed: $(tail -3 "$tmp/decode.err")"
cat "$tmp/decode.txt" | cut -c1-240
published=$(sed -n 's/.*"frames":\([0-9]*\).*/\1/p' "$tmp/mapper.json")
[ -n "$published" ] && [ "$published" -gt 0 ] || fail "mmm-mapper published no frames: $(cat "$tmp/mapper.json")"
check() { # channel type expected-count (or 0 = at least one)
    local l; l=$(grep "^$1 " "$tmp/decode.txt") || fail "$1 not on the bus"
    case "$l" in "$1 $2 decoded="*" failed=0"*) ;; *) fail "$1 not decoded as $2: $l" ;; esac
    local n; n=$(printf '%s\n' "$l" | sed -n 's/.* decoded=\([0-9]*\) .*/\1/p')
    if [ "$3" -gt 0 ]; then [ "$n" -eq "$3" ] || fail "$1: $n decoded, want $3"
    else [ "$n" -ge 1 ] || fail "$1: nothing decoded"; fi
}
check CAMERA mmm_msg.image_t "$frames"
check MMM_EDGES mmm_msg.edges_t "$published"
check MMM_STATUS mmm_msg.status_t 0
# and without our jar the lookup knows none of them
java -cp "$lcm_jar:$cls" MmmLogDecode "$tmp/bus.lcmlog" > "$tmp/decode_nojar.txt" 2>/dev/null ||
    fail "MmmLogDecode (no jar) failed"
grep -q '^MMM_EDGES - decoded=0 ' "$tmp/decode_nojar.txt" ||
    fail "MMM_EDGES decoded without the mmm jar: $(cat "$tmp/decode_nojar.txt")"
echo "test_spy: CAMERA $frames, MMM_EDGES $published frames and MMM_STATUS decoded by lcm-spy's lookup"
