#!/usr/bin/env bash
# Learners: one array task per learner slot (one GPU, or a few CPU cores), each running
# `pianola learner --scheduler` (one specialist job after another, by lease) and a
# `pianola ckpt serve` on its own node-local checkpoint directory.
#
#   sbatch learners.sbatch                                  # 8 GPU learners
#   sbatch --array=0-31 --gres=none --cpus-per-task=4 learners.sbatch   # 32 CPU learners
#
# Preemption and requeue: on SIGTERM a learner checkpoints and gives its job back (`released`:
# queued again at once, no attempt counted), so another learner resumes it from that checkpoint;
# then this script hands the newest checkpoint of every job it trained to PIANOLA_STORE (served by
# scheduler.sbatch), because this task's node-local directory and its ckpt serve go away with it.
# What a requeue loses is the replay buffer (not checkpointed; a resumed job refills 4 x batch
# transitions before training again). Before the time limit the task requeues itself (lib.sh).
# A node that dies without SIGTERM: the lease expires after PIANOLA_LEASE s and the job resumes
# from the newest checkpoint still reachable: the last hand-off (every PIANOLA_HANDOFF_EVERY s).
#SBATCH --job-name=pianola-learner
#SBATCH --array=0-7
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=4
#SBATCH --gres=gpu:1
#SBATCH --mem=8G
#SBATCH --time=1-00:00:00
#SBATCH --requeue
#SBATCH --signal=B:USR1@120
#SBATCH --open-mode=append
#SBATCH --output=%x-%A_%a.out
set -euo pipefail

# shellcheck source=pianola.env
source "${PIANOLA_ENV:-${SLURM_SUBMIT_DIR:-.}/pianola.env}"
# shellcheck source=lib.sh
source "$PIANOLA_SLURM_DIR/lib.sh"

pianola_dds_setup
slot="${SLURM_ARRAY_JOB_ID:-$SLURM_JOB_ID}_${SLURM_ARRAY_TASK_ID:-0}"
ckpt="$PIANOLA_LOCAL_ROOT/learner-$slot"
mkdir -p "$ckpt"

# Per-slot compute settings: libtorch threads = this task's CPUs; CUDA when Slurm gave a GPU
# (droq.cuda falls back to the CPU, with the device named in the log, when libtorch lacks CUDA).
threads=${SLURM_CPUS_PER_TASK:-1}
cuda=false
if [ -n "${CUDA_VISIBLE_DEVICES:-}" ] && [ "${CUDA_VISIBLE_DEVICES}" != NoDevFiles ]; then cuda=true; fi
set_arg="droq.threads=$threads,droq.cuda=$cuda${PIANOLA_LEARNER_SET:+,$PIANOLA_LEARNER_SET}"
export OMP_NUM_THREADS=$threads

# The highest N of the v<N>.pnl files in directory $1 (nothing if none).
newest_version() {
  find "$1" -maxdepth 1 -name 'v*.pnl' -printf '%f\n' 2>/dev/null | sed -n 's/^v\([0-9][0-9]*\)\.pnl$/\1/p' | sort -n | tail -n 1
}
# Copies the newest v<N>.pnl of every job in $ckpt to $PIANOLA_STORE/<job>/ unless the store has
# that version or a newer one (hidden temporary, then rename: ckpt serve ignores hidden files), and
# drops the store's older versions of that job.
handoff() {
  [ -n "$PIANOLA_STORE" ] || return 0
  local dir job v newest stored old
  for dir in "$ckpt"/*/; do
    [ -d "$dir" ] || continue
    job=$(basename "$dir")
    newest=$(newest_version "$dir")
    [ -n "$newest" ] || continue
    stored=$(newest_version "$PIANOLA_STORE/$job")
    [ -z "$stored" ] || [ "$stored" -lt "$newest" ] || continue
    mkdir -p "$PIANOLA_STORE/$job"
    if [ ! -e "$PIANOLA_STORE/$job/v$newest.pnl" ]; then
      if ! { cp "$dir/v$newest.pnl" "$PIANOLA_STORE/$job/.v$newest.pnl.$slot" &&
        mv -f "$PIANOLA_STORE/$job/.v$newest.pnl.$slot" "$PIANOLA_STORE/$job/v$newest.pnl"; }; then
        rm -f "$PIANOLA_STORE/$job/.v$newest.pnl.$slot"
        continue
      fi
    fi
    for old in "$PIANOLA_STORE/$job"/v*.pnl; do
      v=${old##*/v}
      v=${v%.pnl}
      [[ $v =~ ^[0-9]+$ ]] && [ "$v" -lt "$newest" ] && rm -f "$old"
    done
  done
  return 0
}
# After the learner has exited: hand off, then give the store one rescan before this node's ckpt
# serve stops (a learner resuming one of these jobs keeps trying to pull for 20 s).
final_handoff() {
  handoff
  sleep 3
}

pianola_log "learner $slot on $(hostname): --out $ckpt, --set $set_arg, store ${PIANOLA_STORE:-none}"
pianola_main pianola learner --scheduler --out "$ckpt" --set "$set_arg" "${PIANOLA_DDS_FLAGS[@]}"
pianola_helper pianola ckpt serve "$ckpt" "${PIANOLA_DDS_FLAGS[@]}"
PIANOLA_TICK=handoff
PIANOLA_TICK_S=$PIANOLA_HANDOFF_EVERY
PIANOLA_AFTER_MAIN=final_handoff
pianola_wait
