#!/usr/bin/env bash
# GPU check (issue 3): the thesis protocol for the Taichi drivers on a CUDA GPU at
# 1k, 10k, 75k and 1M particles, numba-parallel at 75k beside them, SPHERIC Test 2 (the
# MARIN dam break, DBC walls) at dx = 0.02 and 0.01 m on the device-resident driver (200
# steps of the collapse; DualSPHysics' published H100 figures, 0.97 and 3.78 ms per step,
# are the anchors the report sets beside them), and the hardware record. One JSON line per run in $OUT/gpu_bench.jsonl (default ./gpu-bench), a summary
# on stdout. About 3-4 minutes on an H100 (mostly compilation, once per process).
# Usage: scripts/gpu_bench.sh [ARCH]   (ARCH: cuda (default), vulkan, auto)
set -euo pipefail
cd "$(dirname "$0")/.."
arch=${1:-cuda}
out=${OUT:-gpu-bench}
mkdir -p "$out"
py=${PYTHON:-.venv/bin/python}
[ -x "$py" ] || py=python3
"$py" -m sph_core info > "$out/hardware.json"
echo "== hardware"; cat "$out/hardware.json"
: > "$out/gpu_bench.jsonl"
run() {
  if "$py" -m sph_core bench "$@" --json --compact >> "$out/gpu_bench.jsonl"; then :; else
    echo "{\"failed\": \"$*\"}" >> "$out/gpu_bench.jsonl"; fi
}
for n in 1000 10000 75000 1000000; do
  for d in taichi taichi-hostsort; do
    echo "== $d n=$n arch=$arch" >&2
    run --driver "$d" --arch "$arch" --n "$n"
  done
done
for h in prime linear; do run --driver numba-parallel --n 75000 --hash "$h"; done
for dx in 0.02 0.01; do
  echo "== taichi spheric-test2 dx=$dx arch=$arch" >&2
  run --driver taichi --arch "$arch" --hash linear --scene spheric-test2 --dx "$dx" --steps 200 --warmup 20
done
"$py" - "$out/gpu_bench.jsonl" <<'PY'
import json, sys
print(f"{'driver':18s} {'arch':12s} {'scene':14s} {'hash':7s} {'n':>8s} {'walls':>8s} {'mean ms':>9s} {'median':>9s} {'min':>9s} {'max':>9s}")
for line in open(sys.argv[1]):
    d = json.loads(line)
    if "failed" in d:
        print("FAILED:", d["failed"]); continue
    arch = d["driver_info"].get("arch")
    if d["diverged"]:
        print(f"{d['driver']:18s} {arch:12s} DIVERGED: {d['divergence']}"); continue
    walls = d["driver_info"].get("n_wall", 0)
    print(f"{d['driver']:18s} {arch:12s} {d['scene']['name']:14s} {d['scene']['hash']:7s} {d['n']:8d} {walls:8d} {d['mean_ms']:9.3f} "
          f"{d['median_ms']:9.3f} {d['min_ms']:9.3f} {d['max_ms']:9.3f}")
PY
