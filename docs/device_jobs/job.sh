#!/usr/bin/env bash
# Device job: train/evaluate transition_ablation variants; outputs back through $OUT.
# usage: bash docs/device_jobs/job.sh TIME_LIMIT_S VARIANT... [-- EXTRA ARGS]
set -u
t0=$(date +%s)
limit=$1; shift
source docs/device_jobs/lib.sh && install_wheels || exit 9
mkdir -p runs/abl
left=$(( limit - ($(date +%s) - t0) ))
echo "install took $(( $(date +%s) - t0 )) s; time limit for training $left s"
python -m experiments.transition_ablation --out runs/abl --resume --time_limit $left "$@" 2>&1 | tee $OUT/log.txt | grep -v "^\s*[0-9]*%|" | tail -60
tar --exclude='*/checkpoints' -czf $OUT/abl.tgz -C runs abl
save_latest_checkpoints runs/abl abl
ls -la $OUT; du -sh runs/abl
echo "job wall $(( $(date +%s) - t0 )) s"
