#!/usr/bin/env bash
# tsan.sh - ThreadSanitizer over the two-thread mapper (optional; not part of CI: it builds
# a third tree). Builds test_mapper_threads and mmm-mapper in build-tsan/ and runs the test
# twice: OpenCV sequential (only the mapper's own two threads run: no race suppressed), then
# OpenCV on 2 threads with tools/tsan.supp (races TSan reports inside uninstrumented OpenCV/
# oneTBB). Any report fails.
#   tools/tsan.sh [--build DIR]   (default build-tsan/)
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
build="$here/build-tsan"
while [ $# -gt 0 ]; do
    case "$1" in
        --build) build=$2; shift ;;
        -h|--help) sed -n '2,7p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "usage: tools/tsan.sh [--build DIR]" >&2; exit 2 ;;
    esac
    shift
done
cmake -S "$here" -B "$build" -G Ninja -DCMAKE_BUILD_TYPE=RelWithDebInfo \
    -DCMAKE_C_FLAGS=-fsanitize=thread -DCMAKE_CXX_FLAGS=-fsanitize=thread \
    -DCMAKE_EXE_LINKER_FLAGS=-fsanitize=thread >/dev/null
cmake --build "$build" -j "$(nproc)" --target test_mapper_threads mmm-mapper
fail=0
gdal=$(mktemp)
echo "deadlock:libgdal.so" > "$gdal"   # imgcodecs' GDAL takes its mutexes in an order TSan flags
for cv in 1 2; do
    supp=$gdal
    [ "$cv" = 2 ] && supp=$here/tools/tsan.supp
    opts="halt_on_error=0 exitcode=66 suppressions=$supp"
    log=$(mktemp)
    s=$(date +%s)
    if (cd "$build" && MMM_TEST_PIPE_CV_THREADS=$cv TSAN_OPTIONS="$opts" bin/test_mapper_threads) > "$log" 2>&1 &&
       ! grep -q "WARNING: ThreadSanitizer" "$log"; then
        r="no reports"
    else
        r="REPORTS or failure (log below)"; fail=1; cat "$log" >&2
    fi
    echo "tsan: test_mapper_threads, OpenCV threads $cv in the two-thread run: $r ($(( $(date +%s) - s )) s)"
    rm -f "$log"
done
rm -f "$gdal"
exit $fail
