#!/usr/bin/env bash
# sgoce evolve throughput, 2 local workers: an earlier revision vs the working tree, alternating.
# Usage: bench/bench_evolve.sh REV [PAIRS] [BUDGET]   (e.g. bench/bench_evolve.sh 8a5b785 3 1300)
# REV is checked out in a temporary git worktree and run with this checkout's .venv
# (PYTHONPATH points at it); each run's evaluations/s is read from its summary.json.
set -euo pipefail
cd "$(dirname "$0")/.."
REV=${1:?revision}; PAIRS=${2:-3}; BUDGET=${3:-1300}
PY="$PWD/.venv/bin/python"
TMP=$(mktemp -d)
trap 'git worktree remove --force "$TMP/old" >/dev/null 2>&1 || true; rm -rf "$TMP"' EXIT
git worktree add --detach "$TMP/old" "$REV" >/dev/null 2>&1
run() {  # dir out
  (cd "$1" && PYTHONPATH="$1" "$PY" -c 'import sys; from sgoce_dist.cli import main; sys.argv[0] = "sgoce"; sys.exit(main())' \
     evolve experiments/locomotion.toml --budget "$BUDGET" --workers 2 --quiet --no-figures --out "$2") >/dev/null 2>&1
  "$PY" -c "import json, sys; d = json.load(open(sys.argv[1])); print(f\"{d['rate']:.2f}\")" "$2/summary.json"
}
for k in $(seq "$PAIRS"); do
  a=$(run "$TMP/old" "$TMP/old$k"); b=$(run "$PWD" "$TMP/new$k")
  echo "pair $k: $REV $a evals/s, working tree $b evals/s, ratio $("$PY" -c "print(f'{$b / $a:.2f}')")"
done
