#!/usr/bin/env bash
# Device job for issue 52: walk and trot policies (Go1, three seeds each) and one uncoupled policy over 0.3-2.0 m/s,
# with the URDF's passive joints and SETUP's noise model (authors: a fixed std on a scaled action; ours: brax's learned
# std), trained side by side on one GPU, resumable across calls; once all are done, the studies (CoT, DCM offset and
# the 50-trial push per speed; the uncoupled policy's gait vs speed; the fixed-CPG ablation at 2.2 m/s).
# usage: bash docs/device_jobs/flat_study.sh TIME_LIMIT_S [STAGE [SETUP]]   STAGE: train (default) or study;
#   SETUP: authors (default) or ours; runs in runs/flat52 (authors) or runs/flat52_ours
# Carry .whl (and the run folder when the machine may be cold: checkpoints live there).
set -u
t0=$(date +%s); limit=$1; stage=${2:-train}; setup=${3:-authors}
case $setup in authors) root=runs/flat52 ;; ours) root=runs/flat52_ours ;; *) echo "SETUP must be authors or ours, got $setup"; exit 2 ;; esac
case $stage in train|study) ;; *) echo "STAGE must be train or study, got $stage"; exit 2 ;; esac
source docs/device_jobs/lib.sh && install_wheels || exit 9
mkdir -p $root
left=$(( limit - ($(date +%s) - t0) - 40 ))
if [ "$stage" = train ]; then
  for seed in 0 1 2; do
    python -m experiments.train_flat --setup $setup --gait walk --coupling_strength 5 --speed 0.3 1.5 \
      --num_envs 2048 --num_timesteps 4e7 --num_evals 20 --eval_episodes 0 --seed $seed \
      --out $root/walk_s$seed --resume --time_limit $left > $root/walk_s$seed.log 2>&1 &
    python -m experiments.train_flat --setup $setup --gait trot --coupling_strength 5 --speed 0.3 2.2 \
      --num_envs 2048 --num_timesteps 4e7 --num_evals 20 --eval_episodes 0 --seed $seed \
      --out $root/trot_s$seed --resume --time_limit $left > $root/trot_s$seed.log 2>&1 &
  done
  python -m experiments.train_flat --setup $setup --gait none --speed 0.3 2.0 \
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
  python -m experiments.fixed_cpg --trot_policy $root/trot_s0/policy --episodes 16 --out $root/fixed_cpg 2>&1 | tail -20
fi
name=$(basename $root)
tar --exclude='*/checkpoints' -czf $OUT/$name.tgz -C runs $name
save_latest_checkpoints $root $name
ls -la $OUT; echo "job wall $(( $(date +%s) - t0 )) s"
