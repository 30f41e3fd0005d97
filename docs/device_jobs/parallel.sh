#!/usr/bin/env bash
# Device job for issue 51: several transition_ablation variants trained at once on one GPU, one process each. At the
# authors' 2048 envs one run keeps a GPU about a third busy (133-163k samples/s on an H200 vs 446k at 8192 envs), so
# concurrent runs add up. Each writes runs/abl/train_<variant>; the evaluation is a later call (--evaluate). Returns
# abl.tgz (policies, logs, metrics), abl_ckpt.tgz (newest checkpoints) and abl_snap.tgz (this call's policy snapshots).
# usage: bash docs/device_jobs/parallel.sh TIME_LIMIT_S [--in_turn] [--resuming] VARIANT... [-- EXTRA ARGS]
#   --in_turn: one process training the variants one after the other (the first alone at full speed: to finish it)
#   --resuming: stop at once unless every variant has a checkpoint here (a call meant for a warm machine, which keeps
#     runs/abl, so that a cold one does not start the runs over)
#   carry .whl, and runs/abl when resuming on a machine that may be cold
set -u
t0=$(date +%s); limit=$1; shift
in_turn=0; resuming=0
while [ "${1:-}" = "--in_turn" ] || [ "${1:-}" = "--resuming" ]; do
  [ "$1" = "--in_turn" ] && in_turn=1; [ "$1" = "--resuming" ] && resuming=1; shift
done
variants=(); while [ $# -gt 0 ] && [ "$1" != "--" ]; do variants+=("$1"); shift; done
[ "${1:-}" = "--" ] && shift
if [ $resuming = 1 ]; then
  for v in "${variants[@]}"; do
    ls runs/abl/train_$v/checkpoints/* > /dev/null 2>&1 || { echo "no checkpoint of $v here: not resuming"; exit 7; }
  done
fi
source docs/device_jobs/lib.sh && install_wheels || exit 9
touch /tmp/call_start  # the policy snapshots saved after it are this call's (earlier ones came back)
mkdir -p runs/abl && rm -f runs/abl/log_*.txt  # the archive holds this call's logs only (earlier ones came back)
left=$(( limit - ($(date +%s) - t0) - 30 ))  # 30 s for the archives
echo "install took $(( $(date +%s) - t0 )) s; time limit for training $left s; variants ${variants[*]}"
train() {  # train NAME VARIANT...: one process, its log runs/abl/log_NAME.txt
  local name=$1; shift
  python -m experiments.transition_ablation --variants "$@" --out runs/abl --resume --train_only --time_limit $left \
    "${extra[@]}" > runs/abl/log_$name.txt 2>&1
}
extra=("$@"); pids=(); names=()
if [ $in_turn = 1 ]; then
  names=(in_turn); train in_turn "${variants[@]}" & pids+=($!)
else
  for v in "${variants[@]}"; do names+=("$v"); train "$v" "$v" & pids+=($!); done
fi
for i in "${!pids[@]}"; do
  wait ${pids[$i]}; echo "${names[$i]}: exit status $? (3: stopped at the time limit, resume to go on)"
  grep -v "^\s*[0-9]*%|" runs/abl/log_${names[$i]}.txt | grep "INFO cpgrl_jax.training.train: step\|trained\|stopped\|rror" | tail -6
done
nvidia-smi --query-gpu=name,memory.used,memory.total --format=csv >> $OUT/gpu.txt 2>&1
tar --exclude='*/checkpoints' --exclude='*/snapshots' -czf $OUT/abl.tgz -C runs abl
new=$(cd runs && find abl -mindepth 3 -maxdepth 3 -path '*/snapshots/*' -newer /tmp/call_start)
[ -n "$new" ] && tar -czf $OUT/abl_snap.tgz -C runs $new && [ $(stat -c %s $OUT/abl_snap.tgz) -ge 16000000 ] \
  && echo "abl_snap.tgz over the 16 MiB a call returns: its snapshots stay behind"
save_latest_checkpoints runs/abl abl
save_jax_cache
ls -la $OUT; echo "job wall $(( $(date +%s) - t0 )) s"
