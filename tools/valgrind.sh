#!/usr/bin/env bash
# valgrind memcheck over a subset: test_core, test_map, test_msg, test_mc and short
# mmm-mapper runs on a tiny synthetic log (--detector none; and tiny YOLO with --threads 2
# when models/ holds it). Any memcheck error fails.
#   tools/valgrind.sh [--build DIR]   (default build/, the plain build of tools/test.sh; configured/built if needed)
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build="$here/build"
while [ $# -gt 0 ]; do
    case "$1" in
        --build) build=$2; shift ;;
        -h|--help) sed -n '2,5p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "usage: tools/valgrind.sh [--build DIR]" >&2; exit 2 ;;
    esac
    shift
done
command -v valgrind >/dev/null || { echo "mmm-valgrind: error: valgrind is not installed" >&2; exit 1; }
tests="test_core test_map test_msg test_mc"
cmake -S "$here" -B "$build" -G Ninja >/dev/null
cmake --build "$build" -j "$(nproc)" --target $tests mmm-mapper mmm-synth
vg=(valgrind --tool=memcheck --error-exitcode=1 --leak-check=full --errors-for-leak-kinds=definite
    --show-leak-kinds=definite --track-origins=no --fair-sched=yes -q
    --suppressions="$here/tools/valgrind.supp")
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
fail=0
printf '%-12s %8s %s\n' run seconds result
for t in $tests; do
    s=$(date +%s)
    if (cd "$build/tests" 2>/dev/null || cd "$build"; "${vg[@]}" "$build/bin/$t") > "$tmp/$t.log" 2>&1; then
        r="no errors"
    else r="ERRORS (log below)"; fail=1; cat "$tmp/$t.log" >&2; fi
    printf '%-12s %8d %s\n' "$t" $(( $(date +%s) - s )) "$r"
done
"$build/bin/mmm-synth" -q -n 8 --width 64 --height 48 --jpeg 80 -o "$tmp/tiny.lcmlog" >/dev/null
s=$(date +%s)
if "${vg[@]}" "$build/bin/mmm-mapper" --lcm-url "file://$tmp/tiny.lcmlog?speed=0" \
        --out-url "file://$tmp/out.lcmlog?mode=w" --detector none --threads 0 -q \
        > "$tmp/mapper.log" 2>&1; then r="no errors"
else r="ERRORS (log below)"; fail=1; cat "$tmp/mapper.log" >&2; fi
printf '%-12s %8d %s\n' mmm-mapper $(( $(date +%s) - s )) "$r"
# the two-thread pipeline (tiny YOLO on the detector thread), when the model is installed
if [ -s "$here/models/yolov3-tiny.weights" ]; then
    s=$(date +%s)
    if "${vg[@]}" "$build/bin/mmm-mapper" --lcm-url "file://$tmp/tiny.lcmlog?speed=0" \
            --out-url "file://$tmp/out2.lcmlog?mode=w" --detector yolo --model "$here/models" \
            --set yolo_input_px=64 --threads 2 -q > "$tmp/mapper2.log" 2>&1; then r="no errors"
    else r="ERRORS (log below)"; fail=1; cat "$tmp/mapper2.log" >&2; fi
    printf '%-12s %8d %s\n' mapper-2thr $(( $(date +%s) - s )) "$r"
else
    echo "mapper-2thr: skipped (no models/yolov3-tiny.weights)"
fi
exit $fail
