#!/usr/bin/env bash
# Device job for issue 51: several transition_ablation variants trained at once on one GPU, one process each. At the
# authors' 2048 envs one run keeps a GPU about a third busy (133-163k samples/s on an H200 vs 446k at 8192 envs), so
# concurrent runs add up. Each writes runs/abl/train_<variant>; the evaluation is a later call (--evaluate).
# usage: bash docs/device_jobs/parallel.sh TIME_LIMIT_S VARIANT... [-- EXTRA transition_ablation ARGS]
#   carry .whl, and runs/abl when resuming on a machine that may be cold
set -u
t0=$(date +%s); limit=$1; shift
variants=(); while [ $# -gt 0 ] && [ "$1" != "--" ]; do variants+=("$1"); shift; done
[ "${1:-}" = "--" ] && shift
source docs/device_jobs/lib.sh && install_wheels || exit 9
mkdir -p runs/abl
left=$(( limit - ($(date +%s) - t0) - 30 ))  # 30 s for the archives
echo "install took $(( $(date +%s) - t0 )) s; time limit for training $left s; variants ${variants[*]}"
pids=()
for v in "${variants[@]}"; do
  python -m experiments.transition_ablation --variants "$v" --out runs/abl --resume --train_only --time_limit $left "$@" \
    > runs/abl/log_$v.txt 2>&1 &
  pids+=($!)
done
for i in "${!pids[@]}"; do
  wait ${pids[$i]}; echo "${variants[$i]}: exit status $? (3: stopped at the time limit, resume to go on)"
  grep -v "^\s*[0-9]*%|" runs/abl/log_${variants[$i]}.txt | grep "INFO cpgrl_jax.training.train: step\|trained\|stopped\|rror" | tail -4
done
nvidia-smi --query-gpu=name,memory.used,memory.total --format=csv >> $OUT/gpu.txt 2>&1
tar --exclude='*/checkpoints' -czf $OUT/abl.tgz -C runs abl
save_latest_checkpoints runs/abl abl
save_jax_cache
ls -la $OUT; echo "job wall $(( $(date +%s) - t0 )) s"
