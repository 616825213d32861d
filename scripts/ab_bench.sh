#!/usr/bin/env bash
# Alternating A/B of `bench` between two checkouts (A: the commit before a change, B: this
# one): for each round, each configuration runs on A then on B, so drift in the machine
# hits both alike.  One JSON line per run on stdout; a summary of medians on stderr.
# usage: scripts/ab_bench.sh A_DIR B_DIR [ROUNDS] [N] [STEPS] [WARMUP]
# AB_CONFIGS: the configurations, ';'-separated `bench` options (default: numba-parallel with
# each hash, taichi on the CPU); N, when a configuration has neither --n nor --dx, from the
# fourth argument
set -euo pipefail
A=$1; B=$2; ROUNDS=${3:-2}; N=${4:-75000}; STEPS=${5:-200}; WARMUP=${6:-50}
PY=${PY:-$(cd "$(dirname "$0")/.." && pwd)/.venv/bin/python}
IFS=';' read -r -a CONFIGS <<< "${AB_CONFIGS:-numba-parallel --hash prime;numba-parallel --hash linear;taichi --arch cpu}"
for round in $(seq "$ROUNDS"); do
  for cfg in "${CONFIGS[@]}"; do
    for side in A B; do
      dir=$A; [ "$side" = B ] && dir=$B
      n_arg="--n $N"; [[ " $cfg " == *" --n "* || " $cfg " == *" --dx "* ]] && n_arg=""
      # shellcheck disable=SC2086
      out=$(cd "$dir" && "$PY" -m sph_core bench --driver $cfg $n_arg --steps "$STEPS" \
            --warmup "$WARMUP" --json --compact)
      echo "$out" | "$PY" -c "import json,sys; d=json.load(sys.stdin); print(json.dumps({'round': $round, 'side': '$side', 'config': '$cfg', 'median_ms': d['median_ms'], 'mean_ms': d['mean_ms'], 'arch': d['driver_info'].get('arch'), 'commit_dir': '$dir'}))"
    done
  done
done
