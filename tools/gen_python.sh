#!/usr/bin/env bash
# Regenerates the Python message classes python/mmm_msg/ from lcmtypes/*.lcm with lcm-gen -p.
#   tools/gen_python.sh           rewrite python/mmm_msg/
#   tools/gen_python.sh --check   exit 1 (naming the files) when python/mmm_msg/ differs from
#                                 what lcm-gen makes of lcmtypes/ now (a ctest test runs this)
# The classes are committed so that `pip install python/` needs no lcm-gen. They are LCM 1.3.1's
# (Debian 12's lcm-gen; another version writes other text): $LCM_GEN names the generator,
# default lcm-gen on PATH (ctest passes the one cmake found).
set -euo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
die() { printf 'mmm-gen-python: error: %s\n' "$*" >&2; exit 1; }
mode=write
case "${1:-}" in
    -h|--help) sed -n '2,8p' "$0" | sed 's/^# \{0,1\}//'; exit 0 ;;
    --check) mode=check ;;
    "") ;;
    *) echo "usage: tools/gen_python.sh [--check]" >&2; exit 2 ;;
esac
gen=${LCM_GEN:-lcm-gen}
command -v "$gen" >/dev/null || die "$gen not found (Debian: liblcm-bin)"
ver=$("$gen" --version 2>&1 | head -n1)
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
"$gen" -p --ppath "$tmp" "$here"/lcmtypes/*.lcm >/dev/null
[ -d "$tmp/mmm_msg" ] || die "lcm-gen made no mmm_msg package"
if [ "$mode" = check ]; then
    if ! diff -r -q "$tmp/mmm_msg" "$here/python/mmm_msg" -x __pycache__ >&2; then
        die "python/mmm_msg/ differs from what $gen ($ver) makes of lcmtypes/: run tools/gen_python.sh with LCM 1.3.1's lcm-gen and commit"
    fi
    echo "python/mmm_msg/ matches lcmtypes/ ($(ls "$tmp/mmm_msg" | wc -l) files, $ver)"
else
    rm -rf "$here/python/mmm_msg"
    cp -r "$tmp/mmm_msg" "$here/python/mmm_msg"
    echo "wrote $here/python/mmm_msg/ ($(ls "$tmp/mmm_msg" | wc -l) files, $ver)"
fi
