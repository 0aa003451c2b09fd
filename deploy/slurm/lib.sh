# Helpers for the pianola sbatch scripts, sourced after pianola.env (bash 4.3 or newer).
# shellcheck shell=bash
#
# Signals. On scancel, preemption and requeue Slurm sends SIGTERM to every process of the job, then
# SIGKILL after KillWait (or the partition's GraceTime, on preemption). Before the time limit the
# scripts ask for SIGUSR1 to the batch shell alone (#SBATCH --signal=B:USR1@N); the shell answers
# it by requeueing its own job, which sends that same SIGTERM. So pianola always stops on SIGTERM:
# a learner checkpoints and gives its job back, the scheduler and the actors just stop. The shell
# runs pianola in the background rather than exec'ing it, to catch SIGUSR1 and to forward SIGTERM
# (a second SIGTERM is harmless: pianola's handler only records the request).

pianola_pids=()          # [0]: the main process; the rest: helpers, restarted if they die
pianola_helpers=()       # helper command lines (printf %q), index i+1 in pianola_pids
pianola_stopping=0

pianola_log() { printf '%s pianola-slurm %s: %s\n' "$(date +%H:%M:%S)" "${SLURM_JOB_ID:-?}" "$*" >&2; }

# Sends SIGTERM to the main process (once); pianola_wait stops the helpers after it.
pianola_stop() {
  [ "$pianola_stopping" -eq 0 ] || return 0
  pianola_stopping=1
  if [ "${pianola_pids[0]:-0}" != 0 ]; then
    pianola_log "stopping: SIGTERM to ${pianola_pids[0]}"
    kill -TERM "${pianola_pids[0]}" 2>/dev/null || true
  fi
}

# The time limit is near: requeue this job (Slurm then sends SIGTERM); stop in any case.
pianola_requeue() {
  pianola_log "time limit near: requeueing job ${SLURM_JOB_ID:-?}"
  scontrol requeue "${SLURM_JOB_ID:?}" || { pianola_log "scontrol requeue failed"; pianola_stop; }
}

trap pianola_stop TERM INT
trap pianola_requeue USR1

# pianola_main CMD ARGS...: the process whose end ends the job.
pianola_main() {
  "$@" &
  pianola_pids=("$!" "${pianola_pids[@]:1}")
}

# pianola_helper CMD ARGS...: a process that runs beside the main one and is stopped after it.
pianola_helper() {
  local cmd
  cmd=$(printf '%q ' "$@")
  pianola_helpers+=("$cmd")
  [ "${#pianola_pids[@]}" -gt 0 ] || pianola_pids=(0)
  eval "$cmd &"
  pianola_pids+=("$!")
}

# The DDS configuration (PIANOLA_DDS_CONFIG, exported for pianola and its children): the file
# PIANOLA_DDS_CONFIG_FILE when set, else PIANOLA_DDS_TEMPLATE rendered for this node. A
# PIANOLA_DDS_CONFIG inherited from the submitting shell (e.g. the login node's) is not used.
pianola_dds_setup() {
  if [ -n "${PIANOLA_DDS_CONFIG_FILE:-}" ]; then
    [ -r "$PIANOLA_DDS_CONFIG_FILE" ] || { pianola_log "cannot read PIANOLA_DDS_CONFIG_FILE=$PIANOLA_DDS_CONFIG_FILE"; return 1; }
    PIANOLA_DDS_CONFIG=$PIANOLA_DDS_CONFIG_FILE
  else
    [ -n "${PIANOLA_DDS_TEMPLATE:-}" ] || { pianola_log "set PIANOLA_DDS_CONFIG or PIANOLA_DDS_TEMPLATE"; return 1; }
    PIANOLA_DDS_CONFIG="${TMPDIR:-/tmp}/pianola-dds-${SLURM_JOB_ID:-$$}.xml"
    "$PIANOLA_SLURM_DIR/render-dds-config.sh" "$PIANOLA_DDS_TEMPLATE" "$PIANOLA_DDS_CONFIG" || return 1
  fi
  export PIANOLA_DDS_CONFIG
  PIANOLA_DDS_FLAGS=(--dds "$PIANOLA_DDS" --domain "$PIANOLA_DOMAIN" --dds-config "$PIANOLA_DDS_CONFIG")
  pianola_log "DDS: ${PIANOLA_DDS_FLAGS[*]} on $(hostname)"
}

# Waits until the main process exits, restarting dead helpers and calling the function named by
# PIANOLA_TICK (if any) every PIANOLA_TICK_S seconds; then calls PIANOLA_AFTER_MAIN (if any), sends
# SIGTERM to the helpers, waits for them, and returns the main process's exit status.
pianola_wait() {
  local main=${pianola_pids[0]} rc=0 i p s last_tick=$SECONDS
  while kill -0 "$main" 2>/dev/null; do
    sleep 2 &
    s=$!
    wait "$s" 2>/dev/null || true          # returns at once when a trapped signal arrives
    kill "$s" 2>/dev/null || true
    if [ "$pianola_stopping" -eq 0 ]; then
      for i in "${!pianola_helpers[@]}"; do
        p=${pianola_pids[i + 1]}
        if ! kill -0 "$p" 2>/dev/null; then
          s=0
          wait "$p" 2>/dev/null || s=$?
          pianola_log "helper exited (status $s), restarting: ${pianola_helpers[$i]}"
          eval "${pianola_helpers[$i]} &"
          pianola_pids[i + 1]=$!
        fi
      done
      if [ -n "${PIANOLA_TICK:-}" ] && [ $((SECONDS - last_tick)) -ge "${PIANOLA_TICK_S:-300}" ]; then
        last_tick=$SECONDS
        "$PIANOLA_TICK" || true
      fi
    fi
  done
  wait "$main" 2>/dev/null || rc=$?
  pianola_log "main process exited with status $rc"
  pianola_stopping=1
  if [ -n "${PIANOLA_AFTER_MAIN:-}" ]; then "$PIANOLA_AFTER_MAIN" || true; fi
  for p in "${pianola_pids[@]:1}"; do kill -TERM "$p" 2>/dev/null || true; done
  for p in "${pianola_pids[@]:1}"; do
    while kill -0 "$p" 2>/dev/null; do wait "$p" 2>/dev/null || true; done
  done
  return "$rc"
}
