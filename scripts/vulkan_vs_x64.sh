#!/usr/bin/env bash
# The Taichi drivers on Taichi's Vulkan backend beside its CPU backend (taichi/x64) at
# 1k-25k particles, alternating arch run by run. On a machine whose only Vulkan device is
# software (Mesa's lavapipe: apt-get install mesa-vulkan-drivers libvulkan1) this times
# the GPU code path on the CPU; the labels say which device ran. One JSON line per run in
# $OUT/vulkan_vs_x64.jsonl (default ./gpu-bench), a summary of medians on stdout.
# Usage: scripts/vulkan_vs_x64.sh   (STEPS, WARMUP, NS, REPEATS from the environment;
#        default the quick protocol: 60 steps, first 10 dropped, NS="1000 5000 10000 25000")
set -euo pipefail
cd "$(dirname "$0")/.."
out=${OUT:-gpu-bench}
steps=${STEPS:-60}
warmup=${WARMUP:-10}
ns=${NS:-1000 5000 10000 25000}
repeats=${REPEATS:-1}
mkdir -p "$out"
py=${PYTHON:-.venv/bin/python}
[ -x "$py" ] || py=python3
log="$out/vulkan_vs_x64.jsonl"
: > "$log"
for r in $(seq "$repeats"); do
  for n in $ns; do
    for d in taichi taichi-hostsort; do
      for arch in cpu vulkan; do
        echo "== repeat $r: $d n=$n arch=$arch" >&2
        "$py" -m sph_core bench --driver "$d" --arch "$arch" --n "$n" --steps "$steps" \
          --warmup "$warmup" --json --compact >> "$log" || echo "{\"failed\": \"$d $arch $n\"}" >> "$log"
      done
    done
  done
done
"$py" - "$log" <<'PY'
import json, statistics, sys
from collections import defaultdict
runs = defaultdict(list)
for line in open(sys.argv[1]):
    d = json.loads(line)
    if "failed" in d:
        print("FAILED:", d["failed"]); continue
    runs[(d["driver"], d["n"], d["driver_info"]["arch"], d["driver_info"]["is_gpu"])].append(d["median_ms"])
print(f"{'driver':16s} {'n':>6s} {'median ms (per run)':>22s}  arch (is_gpu)")
for (drv, n, arch, gpu), med in sorted(runs.items(), key=lambda kv: (kv[0][0], kv[0][1], kv[0][2])):
    print(f"{drv:16s} {n:6d} {' / '.join(f'{m:.1f}' for m in med):>22s}  {arch} ({gpu})")
PY
