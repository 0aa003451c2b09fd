#!/usr/bin/env bash
# The fleet's scheduler as a long-running Slurm job, with the checkpoint store beside it and,
# optionally, the Fast DDS discovery server. Pin it to one node so that its database and address
# stay put, and keep it off preemptible partitions:
#
#   sbatch --nodelist=sched01 scheduler.sbatch
#
# Only one runs at a time (--dependency=singleton on the job name). Before the time limit it
# requeues itself (SIGUSR1, see lib.sh); on preemption Slurm requeues it (--requeue). While it is
# down, learners keep training and actors keep stepping; on restart it extends every lease it holds
# by one lease period, so they reattach with their next heartbeat (see README, "Scheduling").
#SBATCH --job-name=pianola-scheduler
#SBATCH --dependency=singleton
#SBATCH --nodes=1
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=2
#SBATCH --mem=2G
#SBATCH --time=7-00:00:00
#SBATCH --requeue
#SBATCH --signal=B:USR1@120
#SBATCH --open-mode=append
#SBATCH --output=%x-%j.out
set -euo pipefail

# shellcheck source=pianola.env
source "${PIANOLA_ENV:-${SLURM_SUBMIT_DIR:-.}/pianola.env}"
# shellcheck source=lib.sh
source "$PIANOLA_SLURM_DIR/lib.sh"

pianola_dds_setup
mkdir -p "$(dirname "$PIANOLA_DB")"
pianola_log "scheduler on $(hostname), database $PIANOLA_DB, restart count ${SLURM_RESTART_COUNT:-0}"

pianola_main pianola scheduler --db "$PIANOLA_DB" --lease "$PIANOLA_LEASE" "${PIANOLA_DDS_FLAGS[@]}"
if [ -n "$PIANOLA_STORE" ]; then
  mkdir -p "$PIANOLA_STORE"
  # Keeps handed-off checkpoints pullable after their learner's job has gone (README, "ckpt serve").
  pianola_helper pianola ckpt serve "$PIANOLA_STORE" "${PIANOLA_DDS_FLAGS[@]}"
fi
if [ "$PIANOLA_RUN_DISCOVERY_SERVER" = 1 ]; then
  # The address and port the discovery-server template points every client at.
  pianola_helper fastdds discovery -i 0 -l "$PIANOLA_DISCOVERY_SERVER" -p 11811
fi
pianola_wait
