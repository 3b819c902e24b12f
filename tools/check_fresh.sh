#!/usr/bin/env bash
# Drift check: does flexirob still install, lint, type-check and pass its fast suite with the
# newest versions its pyproject.toml ranges allow (no .ci/constraints.txt)?
#
# CI installs from the lock (.ci/constraints.txt), so a new release upstream cannot break it;
# this script shows what such a release would break before the lock is refreshed. It makes a
# throwaway venv, installs `.[test]` without constraints, prints the versions that differ from
# the lock, then runs ruff, mypy and the fast test suite and ends with one line per step.
#
#   bash tools/check_fresh.sh            # venv in a temporary folder, removed afterwards
#   KEEP_VENV=/tmp/fresh bash tools/check_fresh.sh   # keep it (to debug what broke)
#
# After it passes, refresh the lock as CONTRIBUTING.md says ("Refreshing the lock").
set -uo pipefail
cd "$(dirname "$0")/.."
root=$(pwd)

venv=${KEEP_VENV:-$(mktemp -d -t flexirob-fresh.XXXXXX)}
[[ -z ${KEEP_VENV:-} ]] && trap 'rm -rf "$venv"' EXIT

echo "== throwaway venv: $venv"
python3 -m venv "$venv" || { echo "FAIL: python3 -m venv"; exit 2; }
py="$venv/bin/python"
"$py" -m pip install --quiet --upgrade pip >/dev/null

echo "== installing .[test] with the newest allowed versions (no constraints)"
if ! "$py" -m pip install --quiet -e "$root[test]"; then
  echo "FAIL: install (the ranges in pyproject.toml cannot be resolved today)"
  exit 1
fi

echo "== versions that differ from .ci/constraints.txt"
"$py" - "$root/.ci/constraints.txt" <<'EOF'
import re, sys
from importlib import metadata

pinned = {}
for line in open(sys.argv[1]):
    m = re.match(r"^([A-Za-z0-9_.\-\[\]]+)==([^\s;]+)", line)
    if m:
        pinned[re.sub(r"[-_.]+", "-", m.group(1).split("[")[0]).lower()] = m.group(2)
changed = []
for dist in metadata.distributions():
    name = re.sub(r"[-_.]+", "-", dist.metadata["Name"]).lower()
    if name in pinned and pinned[name] != dist.version:
        changed.append(f"  {name}: {pinned[name]} (lock) -> {dist.version} (newest)")
print("\n".join(sorted(changed)) if changed else "  none: the lock is up to date")
EOF

declare -A result
run() {  # run NAME CMD...: run a step, remember pass/fail
  local name=$1
  shift
  echo "== $name: $*"
  if "$@"; then result[$name]=pass; else result[$name]=FAIL; fi
}
run ruff "$py" -m ruff check "$root"
run ruff-format "$py" -m ruff format --check "$root"
run mypy "$py" -m mypy --config-file "$root/pyproject.toml"
run fast-tests "$py" -m pytest -q -p no:cacheprovider -n 2 "$root/tests"

echo "== summary (newest versions)"
status=0
for step in ruff ruff-format mypy fast-tests; do
  echo "  $step: ${result[$step]}"
  [[ ${result[$step]} == pass ]] || status=1
done
[[ $status == 0 ]] && echo "all clean: refresh the lock (CONTRIBUTING.md) to take these versions into CI"
exit $status
