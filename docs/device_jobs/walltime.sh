#!/usr/bin/env bash
# Device job for issue 55: README's flat command (at 5e7 samples, the size), launched twice (cold, then warm
# compilation cache), timed by benchmarks.walltime; run it alone on the GPU (concurrent jobs share the card).
# usage: bash docs/device_jobs/walltime.sh [COMMANDS...]   (default: flat; carry .whl)
set -u
t0=$(date +%s)
source docs/device_jobs/lib.sh && install_wheels || exit 9
python -m benchmarks.walltime --commands ${@:-flat} --num_timesteps 5e7 --launches 2 --out $OUT/walltime_gpu 2>&1 \
  | grep -v "^\s*[0-9]*%|" | tail -30
cat $OUT/walltime_gpu/walltime.md
echo "job wall $(( $(date +%s) - t0 )) s"
