#!/usr/bin/env bash
# check_nm.sh - CI check of STYLE 3: the fixed-memory online libraries never call the heap.
#   tools/check_nm.sh [LIB.a ...]   (default: build/mapper/libmmm_mapper.a build/common/libmmm_core.a)
# Fails (exit 1) when `nm -u` lists malloc, calloc, realloc, free (or their aligned /
# C++ cousins) as undefined symbols of any of the libraries; exit 2 on a usage error.
set -euo pipefail
if [ "${1:-}" = "-h" ] || [ "${1:-}" = "--help" ]; then
    sed -n '2,5p' "$0" | sed 's/^# \{0,1\}//'; exit 0
fi
here=$(cd "$(dirname "$0")/.." && pwd)
libs=("$@")
if [ ${#libs[@]} -eq 0 ]; then
    libs=("$here/build/mapper/libmmm_mapper.a" "$here/build/common/libmmm_core.a")
fi
command -v nm >/dev/null || { echo "check_nm: error: nm not found" >&2; exit 2; }
bad=0
for lib in "${libs[@]}"; do
    if [ ! -f "$lib" ]; then
        echo "check_nm: error: $lib does not exist" >&2; exit 2
    fi
    hits=$(nm -u "$lib" | awk '{print $NF}' |
           grep -E '^(malloc|calloc|realloc|free|aligned_alloc|posix_memalign|memalign|valloc|pvalloc|reallocarray|strdup|strndup|_Znwm|_Znam|_ZdlPv|_ZdaPv)$' |
           sort -u || true)
    if [ -n "$hits" ]; then
        echo "check_nm: FAIL: $lib calls the heap: $(echo $hits)" >&2
        bad=1
    else
        echo "check_nm: ok: $(basename "$lib"): no heap symbols"
    fi
done
exit $bad
