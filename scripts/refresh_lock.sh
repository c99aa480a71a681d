#!/usr/bin/env bash
# Re-resolve the locks in requirements/ from pyproject.toml's ranges (docs/dependencies.md).
#   scripts/refresh_lock.sh              keep every pin that still satisfies the ranges
#   scripts/refresh_lock.sh --upgrade    take the newest release each range allows
#   scripts/refresh_lock.sh -P numpy     move one package (any pip-compile option passes on)
# The locks are for CPython 3.11 (what CI, the Dockerfile and this machine run); dev.txt is
# resolved first and the other two are constrained by it, so all three agree on every version.
set -euo pipefail
cd "$(dirname "$0")/.."
tools=${HERITAGE_LOCK_VENV:-.venv-lock}
if [ ! -x "$tools/bin/pip-compile" ]; then
  python3.11 -m venv "$tools" 2>/dev/null || python3 -m venv "$tools"
  "$tools/bin/pip" install --quiet 'pip-tools>=7.4,<8'
fi
compile() {  # compile <output> <pip-compile options...>
  local out=$1; shift
  # PIP_CONFIG_FILE: resolve against the package index alone, not a machine's local wheels
  PIP_CONFIG_FILE=/dev/null "$tools/bin/pip-compile" --quiet --generate-hashes --allow-unsafe \
    --strip-extras --all-build-deps --no-emit-index-url --no-emit-find-links \
    --output-file "$out" "$@" pyproject.toml
  # dev's extra names the project itself ("heritage-repository[test]"): not a dependency
  python3 - "$out" <<'PY'
import re, sys
path = sys.argv[1]
text = open(path).read()
text = re.sub(r"(?m)^# WARNING: pip install will require.*\n(?:#.*\n)?heritage-repository @ .*\n(?:    #.*\n)*", "", text)
text = re.sub(r"(?m)^    # via file://.*\n", "", text)
open(path, "w").write(text)
PY
}
compile requirements/dev.txt --extra test --extra dev "$@"
compile requirements/test.txt --extra test --constraint requirements/dev.txt
compile requirements/run.txt --constraint requirements/dev.txt
echo "locks written: requirements/{run,test,dev}.txt ($(grep -c '==' requirements/dev.txt) pins in dev)"
