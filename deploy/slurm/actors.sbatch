#!/usr/bin/env bash
# Actors: a job array, one task per actor node (or per block of cores), each running
# `pianola agent --actors N`: N `pianola actor --scheduler` processes, restarted when they die.
# The scheduler places every actor on the running job with the fewest actors and evens them out
# as jobs start and end, so actors need no job ids and no state.
#
#   sbatch actors.sbatch                              # 16 tasks x 32 actors
#   sbatch --array=0-63 --cpus-per-task=8 actors.sbatch
#
# Actors are stateless: preemption or a requeue costs only the env steps in flight. Before the time
# limit a task requeues itself (lib.sh); on preemption Slurm requeues it (--requeue).
# How many actors per learner: see deploy/CLUSTER.md ("Sizing"); on CPU learners one is enough.
#SBATCH --job-name=pianola-actors
#SBATCH --array=0-15
#SBATCH --nodes=1
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=32
#SBATCH --mem-per-cpu=1G
#SBATCH --time=1-00:00:00
#SBATCH --requeue
#SBATCH --signal=B:USR1@60
#SBATCH --open-mode=append
#SBATCH --output=%x-%A_%a.out
set -euo pipefail

# shellcheck source=pianola.env
source "${PIANOLA_ENV:-${SLURM_SUBMIT_DIR:-.}/pianola.env}"
# shellcheck source=lib.sh
source "$PIANOLA_SLURM_DIR/lib.sh"

pianola_dds_setup
actors=${PIANOLA_ACTORS_PER_NODE:-${SLURM_CPUS_PER_TASK:-1}}
# One core per actor: MuJoCo and the Eigen policy run single-threaded; keep BLAS/OpenMP from
# spreading onto the neighbours' cores.
export OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1
pianola_log "agent on $(hostname): $actors actors"
pianola_main pianola agent --actors "$actors" "${PIANOLA_DDS_FLAGS[@]}"
pianola_wait
