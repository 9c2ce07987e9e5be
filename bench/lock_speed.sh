#!/usr/bin/env bash
# How long recording finished stages in dvc.lock takes: `dvc commit --force` against avlib.lockfile.record, on the
# same stages of a profile copy (default build/profile-smoke, which `make reproduce PROFILE=smoke` builds), and one
# `dvc status`. Usage: bash bench/lock_speed.sh [PROFILE_COPY] [N_STAGES]
# It records the copy's unused slots (their skipped.json, unchanged), so the copy's dvc.lock ends as it was.
set -euo pipefail
cd "$(dirname "$0")/.."
export PATH="$PWD/.venv/bin:$PATH"
COPY="$(realpath "${1:-build/profile-smoke}")"
N="${2:-3}"
[ -f "$COPY/dvc.lock" ] || { echo "$COPY/dvc.lock: not there; build it with: make reproduce PROFILE=smoke" >&2; exit 2; }
cd "$COPY"
export AVLIB_ROOT="$COPY" PYTHONHASHSEED=0
names=$(python - "$N" <<'EOF'
import sys
from pathlib import Path

from dvc.repo import Repo

with Repo(".") as repo:
    slots = [s.name for s in repo.index.stages if len(s.outs) == 1 and (Path(s.outs[0].def_path) / "skipped.json").is_file()]
print(" ".join(slots[: int(sys.argv[1])]))
EOF
)
[ -n "$names" ] || { echo "$COPY: no unused slots (skipped.json) to record" >&2; exit 2; }
n=$(wc -w <<< "$names")
clock() { local t0=$EPOCHREALTIME; "$@" > /dev/null; awk "BEGIN { printf \"%.1f\", $EPOCHREALTIME - $t0 }"; }
status_s=$(clock dvc status)
# shellcheck disable=SC2086  # one word per stage name
cli_s=$(clock dvc commit --force --quiet $names)
# shellcheck disable=SC2086
record_s=$(clock python -c "import sys; from pathlib import Path; from avlib.lockfile import record; record(Path('.'), sys.argv[1:])" $names)
echo "| $n stages | dvc commit --force ${cli_s} s | avlib.lockfile.record ${record_s} s | dvc status ${status_s} s | load $(cut -d' ' -f1 /proc/loadavg) |"
