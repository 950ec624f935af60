#!/usr/bin/env bash
# ctest test_python: pytest over python/tests with the first interpreter that has numpy, lcm and
# pytest: $MMM_PYTHON, else python/.venv (tools/setup.sh makes it: Debian's python3 with numpy
# and pytest from apt, the lcm wheel from PyPI), else python3 on PATH, else /usr/bin/python3.
# Exit 77 (skip) naming what is missing when none has them.
# Env (set by ctest): MMM_BIN_DIR (the built programs), MMM_TEST_TMP (scratch).
set -uo pipefail
here=$(cd "$(dirname "$0")/.." && pwd)
tmp=${MMM_TEST_TMP:-$here/build/tests/tmp_python}
py=""; why=""
for c in ${MMM_PYTHON:-} "$here/python/.venv/bin/python" python3 /usr/bin/python3; do
    command -v "$c" >/dev/null 2>&1 || continue
    if miss=$("$c" - <<'PY' 2>/dev/null
import importlib.util as u
m = [n for n in ("numpy", "lcm", "pytest") if u.find_spec(n) is None]
print(" ".join(m))
raise SystemExit(1 if m else 0)
PY
); then py=$c; break; fi
    why="$why $c lacks: ${miss:-?};"
done
if [ -z "$py" ]; then
    echo "skip: no Python with numpy, lcm and pytest:$why (tools/setup.sh installs them)"
    exit 77
fi
rm -rf "$tmp"; mkdir -p "$tmp"
echo "python: $py ($("$py" --version 2>&1))"
cd "$here/python" || exit 1
PYTHONPATH="$here/python${PYTHONPATH:+:$PYTHONPATH}" PYTHONDONTWRITEBYTECODE=1 \
    exec "$py" -m pytest -p no:cacheprovider -q -rs --basetemp "$tmp/pytest" tests
