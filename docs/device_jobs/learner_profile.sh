#!/usr/bin/env bash
# Device job for issue 55: where PPO's time goes beside the env loop, flat env at 8192 envs (the size).
# One benchmarks.run process: the env loop row, then PPO rows of the isaacgym preset and of variants that each take
# one part of the learner away (4 of the 5 SGD epochs; the observation normaliser), one report per update; then a
# second process, 4 updates per report (brax's host round trip amortised). Run it alone on the GPU.
# usage: bash docs/device_jobs/learner_profile.sh [ENV]   (default flat; carry .whl)
set -u
t0=$(date +%s); env=${1:-flat}
source docs/device_jobs/lib.sh && install_wheels || exit 9
python -m benchmarks.run --envs $env --num_envs 8192 --steps 50 --ppo_envs 8192 --ppo_iterations 5 \
  --ppo_variants '' 'num_updates_per_batch=1' 'normalize_observations=false' --out $OUT/learner_${env} 2>&1 \
  | grep "^\[bench\]\|rror" | tail -12
echo "first process done at $(( $(date +%s) - t0 )) s"
python -m benchmarks.run --envs $env --num_envs 8192 --steps 50 --ppo_envs 8192 --ppo_iterations 3 \
  --updates_per_report 4 --out $OUT/learner_${env}_4 2>&1 | grep "^\[bench\]\|rror" | tail -6
cat $OUT/learner_${env}/bench.md $OUT/learner_${env}_4/bench.md
echo "job wall $(( $(date +%s) - t0 )) s"
