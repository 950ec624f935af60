#!/usr/bin/env bash
# Runs every mmm test (cmocka under ctest).
#   tools/test.sh              plain build in build/
#   tools/test.sh --sanitize   ASan + UBSan build in build-asan/
# Extra arguments after -- go to ctest (e.g. -- -R test_mc).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
dir=build; opts=()
while [ $# -gt 0 ]; do
    case "$1" in
        --sanitize) dir=build-asan; opts+=(-DMMM_SANITIZE=ON -DCMAKE_BUILD_TYPE=Debug) ;;
        --) shift; break ;;
        -h|--help) sed -n '2,6p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "usage: tools/test.sh [--sanitize] [-- ctest args]" >&2; exit 2 ;;
    esac
    shift
done
jobs=$(nproc 2>/dev/null || echo 2)
cmake -S "$here" -B "$here/$dir" -G Ninja "${opts[@]}" >/dev/null
cmake --build "$here/$dir" -j "$jobs"
export ASAN_OPTIONS=${ASAN_OPTIONS:-detect_leaks=1:abort_on_error=0}
export UBSAN_OPTIONS=${UBSAN_OPTIONS:-print_stacktrace=1:halt_on_error=1}
cd "$here/$dir" && ctest --output-on-failure -j "$jobs" "$@"
