#!/usr/bin/env bash
# Device job for issue 55: where PPO's time goes beside the env loop, at 8192 envs (the size).
# Default (the part not measured yet): the preset at 4 updates per report (brax's host round trip amortised), then a
# jax.profiler trace of 2 steady updates at 1 update per report ($OUT/trace_ENV/*/profile.md summarises it: the GPU's
# busy share and its longest kernels, the host's longest calls). --variants: the preset and the variants that each take
# one part of the learner away (4 of the 5 SGD epochs; the observation normaliser), 1 update per report (measured in
# stop 63 on an H200: benchmarks/NOTES.md 18). Each process compiles its rows (70-90 s a row on an H200). Run it alone
# on the GPU; about 5 minutes by default, 7.5 with --variants.
# usage: bash docs/device_jobs/learner_profile.sh [--variants] [ENV]   (default flat; carry .whl)
set -u
t0=$(date +%s); variants=0
[ "${1:-}" = "--variants" ] && { variants=1; shift; }
env=${1:-flat}
source docs/device_jobs/lib.sh && install_wheels || exit 9
bench() { python -m benchmarks.run --envs $env --num_envs 8192 --steps 50 --ppo_envs 8192 "$@" 2>&1 \
  | grep "^\[bench\]\|rror" | tail -12; }
if [ $variants = 1 ]; then
  bench --ppo_iterations 5 --ppo_variants '' 'num_updates_per_batch=1' 'normalize_observations=false' \
    --out $OUT/learner_${env}
else
  bench --ppo_iterations 5 --updates_per_report 4 --out $OUT/learner_${env}_4
  echo "first process done at $(( $(date +%s) - t0 )) s"
  bench --ppo_iterations 3 --profile $OUT/trace_${env} --out $OUT/learner_${env}_trace
  # the summary comes back; the raw trace only where it fits a returned file (16 MiB)
  find $OUT/trace_${env} -type f -size +15M -print -delete
fi
cat $OUT/learner_${env}*/bench.md $OUT/trace_${env}/*/profile.md 2>/dev/null | head -80
echo "job wall $(( $(date +%s) - t0 )) s"
