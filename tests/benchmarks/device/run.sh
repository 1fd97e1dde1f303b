#!/bin/bash
# The GPU measurements of the README, in device-tool calls of at most 600 s each. After pack.sh:
#   run(carry=[".gpu/a"], command="bash .gpu/a/stage.sh")
#   run(carry=[".gpu/b"], command="source .gpu/b/install.sh && bash tests/benchmarks/device/run.sh verify")
#   ... then, within 30 s of each reply, the same with "bench" and "optimize".
# Every step writes $OUT/<step>.log; $OUT/steps.txt has each step's exit status and seconds. A step's timeout is
# capped so that the call ends before the tool's limit.
set -u
export PYTHONUNBUFFERED=1 XLA_PYTHON_CLIENT_PREALLOCATE=false
deadline=$(( $(date +%s) + 570 ))
if [ ! -f /tmp/site/warp/bin/warp-clang.so ]; then  # Warp's CPU compiler, left out by ../shared/device/pack.sh
  cat /tmp/gpu/clang.xz.aa .gpu/b/clang.xz.ab | xz -d -T0 > /tmp/site/warp/bin/warp-clang.so
fi
[ -e ../shared ] || ln -s "$PWD/.gpu/b/shared" ../shared

step() {  # step NAME MAX_SECONDS COMMAND...
  local name=$1 limit=$2 left start
  shift 2
  left=$(( deadline - $(date +%s) - 5 ))
  [ "$left" -lt "$limit" ] && limit=$left
  if [ "$limit" -le 5 ]; then echo "$name: skipped, no time left" | tee -a "$OUT/steps.txt"; return; fi
  start=$(date +%s)
  timeout "$limit" "$@" > "$OUT/$name.log" 2>&1
  echo "$name: exit $? after $(( $(date +%s) - start )) s (limit $limit s)" | tee -a "$OUT/steps.txt"
  tail -n 20 "$OUT/$name.log"
}

case "${1:-}" in
  verify)
    nvidia-smi --query-gpu=name,driver_version,memory.total --format=csv,noheader
    step pytest_cuda 300 python -m pytest -m cuda -q -p no:cacheprovider -rs tests/simulation tests/view \
      tests/kernels/test_indirect.py tests/optimize/test_warp_grad.py
    step simulate 120 kido simulate --device cuda --out "$OUT/simulate" ;;
  bench)
    step bench_office 150 python tests/benchmarks/bench_indirect.py --device cuda --part office
    step bench_s2 70 python tests/benchmarks/bench_indirect.py --device cuda --part s2
    step ablation 200 python tests/benchmarks/bench_indirect.py --device cuda --part ablation
    step bench_view 120 python tests/benchmarks/bench_view.py --device cuda --app
    step accuracy 150 python tests/benchmarks/bench_accuracy.py --device cuda --samples 4,16,64,256,1024,4096 \
      --out "$OUT/accuracy" ;;

  optimize)
    step opt3 160 python examples/optimize_office.py --luminaires 3 --starts 3 --device cuda --out "$OUT/opt3"
    step opt6 220 python examples/optimize_office.py --luminaires 6 --starts 3 --device cuda --out "$OUT/opt6"
    step kido_optimize 150 kido optimize scenes/office/office.gltf --task 34.2 --vary position,rotation,dimming \
      --resolution 32 --device cuda --out "$OUT/kido_optimize" ;;
  *) echo "usage: run.sh verify|bench|optimize"; exit 2 ;;
esac
# the device tool returns 8 files at most: keep the logs and the small results
find "$OUT" -mindepth 2 -type f ! -name '*.md' ! -name 'report.json' ! -name 'plan.png' -delete
