#!/usr/bin/env bash
# Device job for issue 52: walk and trot policies (Go1, three seeds each) and one uncoupled policy over 0.3-2.0 m/s,
# with the authors' noise model and the URDF's passive joints, trained side by side on one GPU, resumable across
# calls; once all are done, the studies.
# usage: bash docs/device_jobs/flat_study.sh TIME_LIMIT_S [STAGE]   STAGE: train (default) or study
# Carry .whl (and runs/flat52 when the machine may be cold: checkpoints live there).
set -u
t0=$(date +%s); limit=$1; stage=${2:-train}
source docs/device_jobs/lib.sh && install_wheels || exit 9
root=runs/flat52; mkdir -p $root
left=$(( limit - ($(date +%s) - t0) - 40 ))
if [ "$stage" = train ]; then
  for seed in 0 1 2; do
    python -m experiments.train_flat --setup authors --gait walk --coupling_strength 5 --speed 0.3 1.5 \
      --num_envs 2048 --num_timesteps 4e7 --num_evals 20 --eval_episodes 0 --seed $seed \
      --out $root/walk_s$seed --resume --time_limit $left > $root/walk_s$seed.log 2>&1 &
    python -m experiments.train_flat --setup authors --gait trot --coupling_strength 5 --speed 0.3 2.2 \
      --num_envs 2048 --num_timesteps 4e7 --num_evals 20 --eval_episodes 0 --seed $seed \
      --out $root/trot_s$seed --resume --time_limit $left > $root/trot_s$seed.log 2>&1 &
  done
  python -m experiments.train_flat --setup authors --gait none --speed 0.3 2.0 \
    --num_envs 2048 --num_timesteps 4e7 --num_evals 20 --eval_episodes 0 --seed 0 \
    --out $root/none_s0 --resume --time_limit $left > $root/none_s0.log 2>&1 &
  wait
  for f in $root/*.log; do echo "== $f"; grep -v "^\s*[0-9]*%|" $f | tail -4; done
else
  p() { echo $root/$1_s0/policy $root/$1_s1/policy $root/$1_s2/policy; }
  python -m experiments.flat_gait_transition --walk_policy $(p walk) --trot_policy $(p trot) \
    --speeds 0.3 0.5 0.7 0.9 1.1 1.3 1.5 --episodes 50 --trials 50 --out $root/study 2>&1 | tail -40
  python -m experiments.flat_gait_transition --gaits none --none_policy $root/none_s0/policy \
    --speeds 0.3 0.5 0.8 1.1 1.4 1.7 2.0 --episodes 50 --trials 10 --out $root/study_none 2>&1 | tail -20
fi
tar --exclude='*/checkpoints' -czf $OUT/flat52.tgz -C runs flat52
save_latest_checkpoints runs/flat52 flat52
ls -la $OUT; echo "job wall $(( $(date +%s) - t0 )) s"
