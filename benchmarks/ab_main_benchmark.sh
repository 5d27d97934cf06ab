#!/bin/bash
# The make-main benchmark command, an older commit beside this checkout, interleaved
# rounds in fresh processes (benchmarks/RESULTS.md, "The benchmark: policies together").
#   [OLD_WORKERS=W] benchmarks/ab_main_benchmark.sh OLD_COMMIT [ROUNDS]
# The old commit is checked out into a temporary git worktree and warmed once (its numba
# cache), then flown with --workers W (default 1); every round checks that the three
# results.csv are byte-identical.
set -euo pipefail
old=${1:?usage: $0 OLD_COMMIT [ROUNDS]}
rounds=${2:-2}
root=$(git rev-parse --show-toplevel)
py="$root/.venv/bin/python"
tmp=$(mktemp -d)
git -C "$root" worktree add -f -q "$tmp/old" "$old"
trap 'git -C "$root" worktree remove --force "$tmp/old"; rm -rf "$tmp"' EXIT
cmd=(benchmark --policies smc,asmc,smc-bl,asmc-bl,pid,ppo:baselines/models/ppo_fleet,ppo:baselines/models/ppo_paper
     --scenarios paper,paper_uncertain,paper_faults,chain5_faults --episodes 10 --seed 0
     --overwrite --quiet)
(cd "$tmp/old" && PYTHONPATH="$tmp/old" "$py" -m auv_coord_env benchmark --policies pid,smc-bl \
   --scenarios paper_faults,chain5_faults --episodes 1 --duration 2 --out "$tmp/warm" --quiet)
old_workers=${OLD_WORKERS:-1}
for r in $(seq "$rounds"); do
  echo "round $r, load $(cut -d' ' -f1-3 /proc/loadavg)"
  (cd "$tmp/old" && PYTHONPATH="$tmp/old" /usr/bin/time -f "old ($old) --workers $old_workers: %e s wall %U s user" \
     "$py" -m auv_coord_env "${cmd[@]}" --workers "$old_workers" --out "$tmp/old_$r") 2>&1 | tail -1
  (cd "$root" && /usr/bin/time -f "now --workers 1: %e s wall %U s user" \
     "$py" -m auv_coord_env "${cmd[@]}" --out "$tmp/w1_$r") 2>&1 | tail -1
  (cd "$root" && /usr/bin/time -f "now --workers 2: %e s wall %U s user" \
     "$py" -m auv_coord_env "${cmd[@]}" --workers 2 --out "$tmp/w2_$r") 2>&1 | tail -1
  cmp "$tmp/old_$r/results.csv" "$tmp/w1_$r/results.csv"
  cmp "$tmp/old_$r/results.csv" "$tmp/w2_$r/results.csv"
  echo "round $r: the three results.csv are identical"
done
