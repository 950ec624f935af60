#!/usr/bin/env bash
# check_online_link.sh - CI check of STYLE 1: the online libraries (mapper, localizer) use no
# offline, eval, synth or import code, neither by their link line nor by any symbol.
#   tools/check_online_link.sh --online LIB.a[,LIB.a...] --allowed LIB.a[,...] --forbidden LIB.a[,...]
#                              [--link-line FILE ...]
# Every undefined mmm_* symbol of an online library must be defined in that library or an
# allowed one, and no forbidden library may define it. Each --link-line FILE holds one online
# target's link libraries (written by CMake); none may name a forbidden target.
# Exit 0 clean, 1 a violation (named), 2 usage error.
set -euo pipefail
usage() { sed -n '2,9p' "$0" | sed 's/^# \{0,1\}//'; }
online=""; allowed=""; forbidden=""; links=()
while [ $# -gt 0 ]; do
    case "$1" in
        --online) online=$2; shift ;;
        --allowed) allowed=$2; shift ;;
        --forbidden) forbidden=$2; shift ;;
        --link-line) links+=("$2"); shift ;;
        -h|--help) usage; exit 0 ;;
        *) echo "check_online_link: error: unknown argument $1" >&2; usage >&2; exit 2 ;;
    esac
    shift
done
[ -n "$online" ] && [ -n "$allowed" ] && [ -n "$forbidden" ] ||
    { echo "check_online_link: error: --online, --allowed and --forbidden are required" >&2; exit 2; }
command -v nm >/dev/null || { echo "check_online_link: error: nm not found" >&2; exit 2; }
IFS=, read -r -a on_libs <<< "$online"
IFS=, read -r -a ok_libs <<< "$allowed"
IFS=, read -r -a bad_libs <<< "$forbidden"
for f in "${on_libs[@]}" "${ok_libs[@]}" "${bad_libs[@]}"; do
    [ -f "$f" ] || { echo "check_online_link: error: $f does not exist" >&2; exit 2; }
done
defs() { nm -g --defined-only "$@" 2>/dev/null | awk 'NF >= 3 {print $NF}' | sort -u; }
tmp=$(mktemp -d); trap 'rm -rf "$tmp"' EXIT
defs "${ok_libs[@]}" > "$tmp/ok"
defs "${bad_libs[@]}" > "$tmp/bad"
[ -s "$tmp/bad" ] || { echo "check_online_link: error: the forbidden libraries define nothing" >&2; exit 2; }
fail=0
for lib in "${on_libs[@]}"; do
    name=$(basename "$lib")
    defs "$lib" > "$tmp/self"
    nm -u "$lib" | awk '$1 == "U" {print $2}' | grep '^mmm_' | sort -u > "$tmp/und" || true
    n_out=$(comm -23 "$tmp/und" "$tmp/self" | wc -l)
    hit=$(comm -12 "$tmp/und" "$tmp/bad" | tr '\n' ' ')
    if [ -n "$hit" ]; then
        echo "check_online_link: FAIL: $name uses symbols of forbidden libraries: $hit" >&2; fail=1
    fi
    miss=$(comm -23 "$tmp/und" "$tmp/self" | comm -23 - "$tmp/ok" | tr '\n' ' ')
    if [ -n "$miss" ]; then
        echo "check_online_link: FAIL: $name uses mmm_ symbols no allowed library defines: $miss" >&2
        fail=1
    fi
    [ "$fail" = 0 ] && echo "check_online_link: ok: $name: $n_out mmm_ symbols from outside it, all from allowed libraries"
done
for f in "${links[@]}"; do
    [ -f "$f" ] || { echo "check_online_link: error: $f does not exist" >&2; exit 2; }
    line=$(tr ';' ' ' < "$f")
    for lib in "${bad_libs[@]}"; do
        t=$(basename "$lib" .a); t=${t#lib}
        if printf ' %s ' "$line" | grep -q " $t "; then
            echo "check_online_link: FAIL: $(basename "$f") links $t: $line" >&2; fail=1
        fi
    done
    [ "$fail" = 0 ] && echo "check_online_link: ok: $(basename "$f" .txt) links only: $line"
done
exit $fail
