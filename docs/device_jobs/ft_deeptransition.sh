#!/usr/bin/env bash
# Device job for issue 51: PPO in the authors' setup started from their own policy (deeptransition_a1). If our PPO
# matches theirs, fine-tuning keeps their course crossed; if it destroys the policy, our PPO (or the untrained
# critic) is what differs. Then the same on our random courses (--course ours): does their gait generalise?
# usage: bash docs/device_jobs/ft_deeptransition.sh TIME_LIMIT_S [SAMPLES]   (default 5e7; carry .whl; runs/ftdt when the machine may be cold)
set -u
t0=$(date +%s); limit=$1; samples=${2:-5e7}
source docs/device_jobs/lib.sh && install_wheels || exit 9
mkdir -p runs/ftdt
left=$(( limit - ($(date +%s) - t0) - 120 ))
python -m experiments.train_gap --setup authors --robot a1 --init_from deeptransition_a1 --num_envs 8192 \
  --num_timesteps $samples --num_evals 10 --out runs/ftdt/authors --resume --time_limit $left 2>&1 \
  | grep -v "^\s*[0-9]*%|" | tail -30
p=runs/ftdt/authors/policy  # or, where --time_limit stopped the run, its newest checkpoint
[ -d $p ] || p=$(ls -d runs/ftdt/authors/checkpoints/[0-9]* 2>/dev/null | sort -t/ -k5 -n | tail -1)
if [ -n "$p" ] && [ -d "$p" ]; then
  echo "evaluating $p"
  python -m experiments.eval_gap --policy $p --course authors --courses 256 \
    --out runs/ftdt/eval 2>&1 | tail -8
fi
tar --exclude='*/checkpoints' -czf $OUT/ftdt.tgz -C runs ftdt
save_latest_checkpoints runs/ftdt ftdt
ls -la $OUT; echo "job wall $(( $(date +%s) - t0 )) s"
