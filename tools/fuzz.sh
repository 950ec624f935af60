#!/usr/bin/env bash
# Builds the libFuzzer targets with clang (build-fuzz/) and runs each for a bounded time.
#   tools/fuzz.sh [--seconds-total S]   (default 60 s shared among all targets)
# Prints executions and findings per target; exits 1 if any target found a crash.
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
total=60
while [ $# -gt 0 ]; do
    case "$1" in
        --seconds-total) total=$2; shift ;;
        -h|--help) sed -n '2,4p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
        *) echo "usage: tools/fuzz.sh [--seconds-total S]" >&2; exit 2 ;;
    esac
    shift
done
command -v clang >/dev/null || { echo "mmm-fuzz: error: clang is not installed (tools/setup.sh installs it)" >&2; exit 1; }
CC=clang CXX=clang++ cmake -S "$here" -B "$here/build-fuzz" -G Ninja -DMMM_FUZZ=ON -DMMM_WERROR=OFF \
    -DCMAKE_BUILD_TYPE=RelWithDebInfo >/dev/null
targets=$(cd "$here/build-fuzz" && ninja -t targets all | sed -n 's/^\(fuzz_[a-z0-9_]*\): .*/\1/p' | sort -u)
[ -n "$targets" ] || { echo "mmm-fuzz: error: no fuzz targets" >&2; exit 1; }
cmake --build "$here/build-fuzz" -j "$(nproc)" --target $targets
n=$(echo "$targets" | wc -w); per=$(( total / n )); [ "$per" -ge 2 ] || per=2
fail=0
printf '%-22s %10s %8s %s\n' target executions seconds result
for t in $targets; do
    name=${t#fuzz_}
    corpus=$(mktemp -d); seeds="$here/tests/fuzz/corpus/$name"
    [ -d "$seeds" ] && cp -r "$seeds/." "$corpus/" 2>/dev/null || true
    log="$here/build-fuzz/$t.log"
    set +e
    ( cd "$here/build-fuzz" && ASAN_OPTIONS=detect_leaks=1 "./bin/$t" -max_total_time="$per" \
        -rss_limit_mb=2048 -artifact_prefix="$here/build-fuzz/$t-" "$corpus" ) > "$log" 2>&1
    rc=$?
    set -e
    execs=$(sed -n 's/^Done \([0-9]*\) runs.*/\1/p' "$log" | tail -1)
    [ -n "$execs" ] || execs=$(grep -o '#[0-9]*' "$log" | tail -1 | tr -d '#')
    if [ $rc -eq 0 ]; then res="no findings"; else res="FINDING (see $log)"; fail=1; fi
    printf '%-22s %10s %8s %s\n' "$name" "${execs:-?}" "$per" "$res"
    rm -rf "$corpus"
done
exit $fail
