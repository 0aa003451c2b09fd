#!/usr/bin/env bash
# Multi-host test (issue 6): a pianola fleet spread over four "hosts" on one machine.
#
# Every host is a Linux network namespace with its own veth link and address; the links meet in a
# fifth namespace that holds a Linux bridge (the "switch"):
#
#     sched (scheduler, submit, status)  ──┐
#     learner (learner, ckpt serve)      ──┤ veth ── bridge in the "switch" namespace
#     actor1 (pianola agent, 1 actor)    ──┤
#     actor2 (pianola agent, 1 actor)    ──┘
#
# Each namespace has its own loopback, and every process runs Cyclone DDS on a config generated
# from deploy/cyclonedds-multihost.xml.in that binds the namespace's veth and turns multicast off,
# so the only way the processes can find and talk to each other is over the veths and the bridge.
#
# Checks:
#   1. discovery across the namespaces: the scheduler's fleet lists the learner and both actors
#      (each on its own host name), and the submitted job is leased and fed by 2 actors;
#   2. mid-run, actor2's link is cut (its switch port goes down): the scheduler logs that the actor
#      went silent once its lease ran out, and the job is left with 1 actor;
#   3. the job still completes: succeeded, with its whole step budget, under its first lease (the
#      learner was never cut off: no expiry, no second grant).
# Timings (discovery, detection of the cut, completion) are printed at the end.
#
# Usage: netns_fleet.sh PATH/TO/pianola      (needs root; exits 77 = skipped without root/netns)
# Set PIANOLA_KEEP_LOGS=1 to keep the temporary directory with every log.
# The EXIT trap stops every process started here and deletes every namespace and link, pass or fail.
set -euo pipefail
export LC_ALL=C   # "." in $EPOCHREALTIME and awk's numbers

PIANOLA=${1:?usage: netns_fleet.sh PATH/TO/pianola}
TEMPLATE="$(cd "$(dirname "${BASH_SOURCE[0]}")/../.." && pwd)/deploy/cyclonedds-multihost.xml.in"

# --- settings -------------------------------------------------------------------------------------
BUDGET=12000        # the job's env-step budget: it must outlast the cut plus a lease or two (at
                    # ~600 env steps/s a job of 6000 ended 5 s after a cut at 2800, before the
                    # scheduler could notice the silence)
CUT_AT_STEPS=1500   # cut actor2 once the job has this many env steps
LEASE_S=5           # scheduler lease; actors heartbeat every lease/3
DOMAIN=68           # each run is isolated by its namespaces anyway; 61..67 are the gtest binaries'
MAX_INDEX=9         # Cyclone participant indices probed per peer (processes per host - 1)
# Phase timeouts, generous (a 2-core machine under load: seen 3-10 s, ~15 s, 4-5.5 s, 40-60 s), and
# together with cleanup (<= 23 s) under ctest's TIMEOUT 300, so a stall fails here, logs and cleans up.
DISCOVERY_TIMEOUT_S=60
PROGRESS_TIMEOUT_S=60
DETECT_TIMEOUT_S=$((4 * LEASE_S + 10))
COMPLETE_TIMEOUT_S=100
SMALL_DROQ="droq.hidden=32,droq.layers=2,droq.batch_size=32,droq.warmup_steps=200"

# Names carry this shell's PID so that parallel runs never clash. Namespaces: pnl<PID>-<host>.
# veths (<= 15 chars): v<PID>h<i> inside host i, v<PID>s<i> its switch port; bridge b<PID>.
ID=$$
PREFIX="pnl${ID}-"
HOSTS=(sched learner actor1 actor2)
NS_SW="${PREFIX}switch"
BRIDGE="b${ID}"
SUBNET="10.77.$((ID % 250 + 2))"   # 10.77.X.0/24, X from the PID; host i is .i
declare -A NS VETH_HOST VETH_SW ADDR DDS_CONFIG
for i in "${!HOSTS[@]}"; do
  h=${HOSTS[$i]}
  n=$((i + 1))
  NS[$h]="${PREFIX}${h}"
  VETH_HOST[$h]="v${ID}h${n}"
  VETH_SW[$h]="v${ID}s${n}"
  ADDR[$h]="${SUBNET}.${n}"
done

skip() { echo "SKIP: $*"; exit 77; }
log() { printf '[netns_fleet %6.1fs] %s\n' "$(elapsed "$T_START")" "$*"; }
now() { echo "$EPOCHREALTIME"; }
elapsed() { awk -v a="$1" -v b="${2:-$EPOCHREALTIME}" 'BEGIN { printf "%.1f", b - a }'; }
T_START=$(now)

# --- preconditions: root and working network namespaces, else skip -------------------------------
[ "$(id -u)" -eq 0 ] || skip "needs root to create network namespaces (uid $(id -u))"
command -v ip >/dev/null 2>&1 || skip "iproute2 (ip) is not installed"
command -v unshare >/dev/null 2>&1 || skip "unshare (util-linux) is not installed"
# python3 reads the status JSON; Debian's own is preferred (a pyenv shim costs a second per call).
PYTHON=/usr/bin/python3
[ -x "$PYTHON" ] || PYTHON=$(command -v python3 2>/dev/null) || skip "python3 is not installed (reads status JSON)"
[ -x "$PIANOLA" ] || { echo "FAIL: $PIANOLA is not an executable"; exit 1; }
[ -r "$TEMPLATE" ] || { echo "FAIL: cannot read $TEMPLATE"; exit 1; }

WORK=$(mktemp -d "${TMPDIR:-/tmp}/pianola-netns-${ID}-XXXXXX")
LOGS="$WORK/logs"
mkdir -p "$LOGS"
CREATED_NS=()   # namespaces this run created (cleanup deletes exactly these)
STARTED=()      # "pid name" of every background process started here
FAILED=0

# --- cleanup: runs on every exit, pass, fail or signal ---------------------------------------------
# Stops the workers first (SIGTERM: the learner checkpoints and gives its job back to the still
# running scheduler), then the scheduler, then anything else left in this run's namespaces (only
# this script starts processes there: the pianola processes and what they spawned), SIGKILL for
# whatever outlives its grace period; then deletes the links and the namespaces.
ns_pids() { for ns in "${CREATED_NS[@]}"; do ip netns pids "$ns" 2>/dev/null || true; done; }
# stop_pids GRACE_S PID...: SIGTERM, up to GRACE_S seconds to exit, then SIGKILL.
stop_pids() {
  local grace=$1 p live
  shift
  [ "$#" -gt 0 ] || return 0
  kill -TERM "$@" 2>/dev/null
  for _ in $(seq 1 $((grace * 5))); do
    live=()
    for p in "$@"; do kill -0 "$p" 2>/dev/null && live+=("$p"); done
    [ "${#live[@]}" -eq 0 ] && return 0
    sleep 0.2
  done
  echo "netns_fleet: SIGKILL for ${live[*]} (still running ${grace}s after SIGTERM)"
  kill -KILL "${live[@]}" 2>/dev/null
  return 0
}
cleanup() {
  local rc=$?
  set +e
  trap - EXIT INT TERM
  if [ "$rc" -ne 0 ] && [ "$rc" -ne 77 ]; then FAILED=1; fi
  local e workers=() sched=()
  for e in "${STARTED[@]}"; do
    if [ "${e#* }" = scheduler ]; then sched+=("${e%% *}"); else workers+=("${e%% *}"); fi
  done
  stop_pids 15 "${workers[@]}"
  stop_pids 5 "${sched[@]}"
  # shellcheck disable=SC2046  # a list of PIDs, split on purpose
  stop_pids 3 $(ns_pids | sort -un)
  wait 2>/dev/null
  for h in "${HOSTS[@]}"; do ip -n "$NS_SW" link del "${VETH_SW[$h]}" 2>/dev/null; done
  ip -n "$NS_SW" link del "$BRIDGE" 2>/dev/null
  for ns in "${CREATED_NS[@]}"; do ip netns del "$ns" 2>/dev/null; done
  for ns in "${CREATED_NS[@]}"; do
    ip netns list | awk '{print $1}' | grep -qxF "$ns" && echo "netns_fleet: WARNING: namespace $ns is still there"
  done
  if [ "$FAILED" -eq 1 ]; then
    echo "================ logs ($WORK) ================"
    find "$LOGS" -type f -name '*.log' | sort | while read -r f; do
      echo "---------------- ${f#"$LOGS"/} (last 80 lines) ----------------"
      tail -n 80 "$f"
    done
  fi
  if [ "$FAILED" -eq 1 ] || [ "${PIANOLA_KEEP_LOGS:-0}" = 1 ]; then
    echo "netns_fleet: logs kept in $WORK"
  else
    rm -rf "$WORK"
  fi
  exit "$rc"
}
trap cleanup EXIT
trap 'exit 130' INT
trap 'exit 143' TERM

fail() { echo "FAIL: $*"; FAILED=1; exit 1; }

# Namespaces left by an earlier run that was killed outright (SIGKILL, e.g. a ctest timeout, gives
# no chance to clean up): named pnl<PID>- after a PID that no longer runs. Remove them first.
for stale in $(ip netns list 2>/dev/null | awk '{print $1}' | grep -E '^pnl[0-9]+-' || true); do
  spid=${stale#pnl}
  spid=${spid%%-*}
  kill -0 "$spid" 2>/dev/null && continue
  echo "netns_fleet: removing stale namespace $stale (its run, pid $spid, is gone)"
  leftover=$(ip netns pids "$stale" 2>/dev/null || true)
  # shellcheck disable=SC2086
  if [ -n "$leftover" ]; then kill -KILL $leftover 2>/dev/null || true; fi
  ip netns del "$stale" 2>/dev/null || true
done

# --- the network -------------------------------------------------------------------------------------
# The first namespace doubles as the probe: if it cannot be created, skip.
if ! ip netns add "$NS_SW" 2>"$LOGS/netns-probe.log"; then
  skip "cannot create network namespaces here: $(cat "$LOGS/netns-probe.log")"
fi
CREATED_NS+=("$NS_SW")
ip -n "$NS_SW" link set lo up
ip -n "$NS_SW" link add "$BRIDGE" type bridge
ip -n "$NS_SW" link set "$BRIDGE" up
for h in "${HOSTS[@]}"; do
  ns=${NS[$h]}
  ip netns add "$ns"
  CREATED_NS+=("$ns")
  ip -n "$ns" link set lo up
  # One veth pair, created directly in its two namespaces (never in the root namespace).
  ip -n "$NS_SW" link add "${VETH_SW[$h]}" type veth peer name "${VETH_HOST[$h]}" netns "$ns"
  ip -n "$NS_SW" link set "${VETH_SW[$h]}" master "$BRIDGE" up
  ip -n "$ns" addr add "${ADDR[$h]}/24" dev "${VETH_HOST[$h]}"
  ip -n "$ns" link set "${VETH_HOST[$h]}" up
done
log "network: ${#HOSTS[@]} hosts on ${SUBNET}.0/24 through bridge $BRIDGE in $NS_SW"
for h in "${HOSTS[@]}"; do log "  $h: namespace ${NS[$h]}, ${VETH_HOST[$h]} ${ADDR[$h]}"; done

# Wait until the bridge forwards on every port and every host's veth has carrier (no STP: at once).
ready=0
for _ in $(seq 1 50); do
  ports=$(bridge -n "$NS_SW" link show 2>/dev/null | grep -c "master $BRIDGE state forwarding" || true)
  carriers=0
  for h in "${HOSTS[@]}"; do
    [ "$(ip netns exec "${NS[$h]}" cat "/sys/class/net/${VETH_HOST[$h]}/carrier" 2>/dev/null)" = 1 ] &&
      carriers=$((carriers + 1))
  done
  if [ "$ports" -eq "${#HOSTS[@]}" ] && [ "$carriers" -eq "${#HOSTS[@]}" ]; then ready=1; break; fi
  sleep 0.2
done
[ "$ready" -eq 1 ] || { bridge -n "$NS_SW" link show; fail "the bridge did not come up ($ports ports forwarding)"; }
log "network: bridge forwarding on every port, every veth has carrier"

# --- Cyclone DDS config per host, from the multi-host template --------------------------------------
# The template has two <Peer> lines (@PEER_1@, @PEER_2@); the first becomes one line per host, the
# others go. @INTERFACE@ becomes the host's veth, @MAX_INDEX@ the participant index bound.
for h in "${HOSTS[@]}"; do
  cfg="$WORK/cyclonedds-$h.xml"
  awk -v iface="${VETH_HOST[$h]}" -v maxidx="$MAX_INDEX" -v peers="${ADDR[sched]} ${ADDR[learner]} ${ADDR[actor1]} ${ADDR[actor2]}" '
    /<Peer address="@PEER_1@"\/>/ {
      indent = $0; sub(/<.*/, "", indent)
      n = split(peers, p, " ")
      for (i = 1; i <= n; i++) printf "%s<Peer address=\"%s\"/>\n", indent, p[i]
      next
    }
    /<Peer address="@PEER_[0-9]+@"\/>/ { next }
    /<NetworkInterface / { gsub(/@INTERFACE@/, iface) }
    /<MaxAutoParticipantIndex>/ { gsub(/@MAX_INDEX@/, maxidx) }
    { print }
  ' "$TEMPLATE" >"$cfg"
  DDS_CONFIG[$h]=$cfg
  # No loopback shortcut: the config names the veth, multicast is off, every peer is a veth address.
  grep -q "<NetworkInterface name=\"${VETH_HOST[$h]}\"/>" "$cfg" || fail "$cfg does not bind ${VETH_HOST[$h]}"
  grep -q '<AllowMulticast>false</AllowMulticast>' "$cfg" || fail "$cfg does not turn multicast off"
  [ "$(grep -c "<Peer address=\"${SUBNET}\.[1-4]\"/>" "$cfg")" -eq 4 ] || fail "$cfg does not list the 4 peers"
  if sed '/<!--/,/-->/d' "$cfg" | grep -qE '@[A-Z_0-9]+@|127\.0\.0\.1|"lo"'; then
    fail "$cfg has a placeholder left or names loopback"
  fi
done
log "dds: per-host Cyclone configs bind the veth, multicast off, peers ${SUBNET}.1-4 (domain $DOMAIN)"

# --- processes ---------------------------------------------------------------------------------------
# start HOST NAME ARGS...: runs `pianola ARGS --dds cyclone ...` in HOST's namespace, with its own
# UTS namespace whose host name is HOST (so `pianola status` shows one host per namespace).
start() {
  local h=$1 name=$2
  shift 2
  # shellcheck disable=SC2016  # $0 and $@ belong to the inner sh
  ip netns exec "${NS[$h]}" unshare --uts -- sh -c 'hostname "$0" && exec "$@"' "$h" \
    "$PIANOLA" "$@" --dds cyclone --domain "$DOMAIN" --dds-config "${DDS_CONFIG[$h]}" >"$LOGS/$name.log" 2>&1 &
  STARTED+=("$! $name")
}
# in_ns HOST ARGS...: a short-lived pianola command on HOST (submit, status).
in_ns() {
  local h=$1
  shift
  ip netns exec "${NS[$h]}" "$PIANOLA" "$@" --dds cyclone --domain "$DOMAIN" --dds-config "${DDS_CONFIG[$h]}"
}
# Every process started is still alive (none crashed or exited).
check_alive() {
  local e p name
  for e in "${STARTED[@]}"; do
    p=${e%% *}
    name=${e#* }
    # gone, or a zombie not yet reaped
    if ! kill -0 "$p" 2>/dev/null || [ "$(awk '{print $3}' "/proc/$p/stat" 2>/dev/null)" = Z ]; then
      fail "$name (pid $p) exited early; see $name.log"
    fi
  done
}

T_PROCS=$(now)
start sched scheduler scheduler --db "$WORK/sched.db" --lease "$LEASE_S"
start learner learner learner --scheduler --out "$WORK/ckpt" --set "$SMALL_DROQ" --checkpoint-every 1
start learner ckpt-serve ckpt serve "$WORK/ckpt"
start actor1 agent-actor1 agent --actors 1 --name actor1 --log-dir "$LOGS/actor1"
start actor2 agent-actor2 agent --actors 1 --name actor2 --log-dir "$LOGS/actor2"
ACTOR1_ID="actor1/actor-0"   # `pianola agent --name N` names its actors N/actor-<i>
ACTOR2_ID="actor2/actor-0"
log "started scheduler (sched), learner + ckpt serve (learner), agents (actor1, actor2)"

# Submit from the scheduler's host; retried while the scheduler is still starting.
submitted=0
for _ in $(seq 1 6); do
  if in_ns sched submit --builtin middle_c --steps "$BUDGET" --json --timeout 20 >"$WORK/submit.json" \
    2>>"$LOGS/submit.log"; then
    submitted=1
    break
  fi
  check_alive
  sleep 2
done
[ "$submitted" -eq 1 ] || fail "submit got no reply from the scheduler across the namespaces"
T_SUBMIT=$(now)
QUEUE=$("$PYTHON" -c 'import json,sys; print(json.load(open(sys.argv[1]))["queue_id"])' "$WORK/submit.json")
log "submitted middle_c as queue $QUEUE ($(elapsed "$T_PROCS" "$T_SUBMIT") s after start)"

# --- status polling ----------------------------------------------------------------------------------
# status.py reads a status body and prints shell assignments (values quoted for eval).
cat >"$WORK/status.py" <<'PY'
import json, shlex, sys
queue, a1, a2 = sys.argv[1:4]
d = json.load(sys.stdin)
jobs = [j for j in d.get("jobs", []) if j.get("queue_id") == queue]
j = jobs[0] if jobs else {}
fleet = d.get("fleet", [])
def has(pred):
    return "1" if any(pred(m) for m in fleet) else "0"
out = {
    "JOB": j.get("job_id", ""), "STATE": j.get("state", "none"), "STEPS": j.get("env_steps", 0),
    "ACTORS": j.get("actors", 0), "LEASES": j.get("leases", 0), "EXPIRATIONS": j.get("expirations", 0),
    "FLEET": ",".join(sorted("%s@%s=%s" % (m["worker"], m["host"], m["role"]) for m in fleet)),
    "HAS_LEARNER": has(lambda m: m["role"] == "learner" and m["host"] == "learner"),
    "HAS_A1": has(lambda m: m["role"] == "actor" and m["worker"] == a1 and m["host"] == "actor1"),
    "HAS_A2": has(lambda m: m["role"] == "actor" and m["worker"] == a2 and m["host"] == "actor2"),
}
for k, v in out.items():
    print("%s=%s" % (k, shlex.quote(str(v))))
PY
JOB="" STATE=none STEPS=0 ACTORS=0 LEASES=0 EXPIRATIONS=0 FLEET="" HAS_LEARNER=0 HAS_A1=0 HAS_A2=0
# poll: one `pianola status --json` from the scheduler's host, reduced to shell variables:
#   JOB STATE STEPS ACTORS LEASES EXPIRATIONS (the queue's job), FLEET (worker@host=role,...),
#   HAS_LEARNER HAS_A1 HAS_A2 (1 when the fleet lists them, each on its own host).
# Returns non-zero when the scheduler did not answer.
poll() {
  local body
  body=$(in_ns sched status --json --timeout 5 2>>"$LOGS/status.log") || return 1
  printf '%s\n' "$body" >"$WORK/last-status.json"
  eval "$("$PYTHON" "$WORK/status.py" "$QUEUE" "$ACTOR1_ID" "$ACTOR2_ID" <"$WORK/last-status.json")"
}
show() { log "job ${JOB:-?} $STATE steps=$STEPS actors=$ACTORS leases=$LEASES | fleet: $FLEET"; }

# --- check 1: discovery across the namespaces ---------------------------------------------------------
T_JOINED=""
deadline=$(( $(date +%s) + DISCOVERY_TIMEOUT_S ))
while [ "$(date +%s)" -lt "$deadline" ]; do
  check_alive
  if poll; then
    if [ "$HAS_LEARNER" = 1 ] && [ "$HAS_A1" = 1 ] && [ "$HAS_A2" = 1 ] && [ "$STATE" = leased ] &&
      [ "$ACTORS" -eq 2 ]; then
      T_JOINED=$(now)
      break
    fi
  fi
  sleep 1
done
[ -n "$T_JOINED" ] || { show; fail "within ${DISCOVERY_TIMEOUT_S}s the fleet did not form across the namespaces"; }
show
log "check 1 passed: learner and both actors found across namespaces, job $JOB leased with 2 actors"

# --- check 2: cut actor2's link mid-run ----------------------------------------------------------------
deadline=$(( $(date +%s) + PROGRESS_TIMEOUT_S ))
while :; do
  check_alive
  if poll && [ "$STEPS" -gt "$CUT_AT_STEPS" ]; then break; fi
  [ "$STATE" = succeeded ] && fail "the job finished before the cut (steps $STEPS); raise BUDGET"
  [ "$(date +%s)" -lt "$deadline" ] || { show; fail "the job did not pass $CUT_AT_STEPS env steps in time"; }
  sleep 1
done
show
[ "$ACTORS" -eq 2 ] || fail "the job lost an actor before the cut"
ip -n "$NS_SW" link set "${VETH_SW[actor2]}" down   # pull actor2's cable at the switch
T_CUT=$(now)
CUT_STEPS=$STEPS
log "cut actor2: ${VETH_SW[actor2]} down at $CUT_STEPS env steps"
[ "$(ip netns exec "${NS[actor2]}" cat "/sys/class/net/${VETH_HOST[actor2]}/carrier")" = 0 ] ||
  fail "actor2's ${VETH_HOST[actor2]} still has carrier after the cut"

T_SILENT="" T_ONE=""
deadline=$(( $(date +%s) + DETECT_TIMEOUT_S ))
while [ "$(date +%s)" -lt "$deadline" ]; do
  if [ -z "$T_SILENT" ] && grep -q "actor $ACTOR2_ID went silent" "$LOGS/scheduler.log"; then
    T_SILENT=$(now)
  fi
  if poll && [ -z "$T_ONE" ] && [ "$ACTORS" -eq 1 ]; then T_ONE=$(now); fi
  if [ -z "$T_ONE" ] && [ "$STATE" = succeeded ]; then
    show; fail "the job finished $(elapsed "$T_CUT" "$(now)") s after the cut, before the silence was seen; raise BUDGET"
  fi
  [ -n "$T_SILENT" ] && [ -n "$T_ONE" ] && break
  sleep 0.5
done
[ -n "$T_SILENT" ] || fail "the scheduler log never said that $ACTOR2_ID went silent"
[ -n "$T_ONE" ] || { show; fail "status never showed the job with 1 actor after the cut"; }
grep -q "actor $ACTOR1_ID went silent" "$LOGS/scheduler.log" && fail "$ACTOR1_ID (never cut) went silent"
show
# The scheduler stamps its log lines HH:MM:SS.mmm (local time): the cut-to-silence time from that
# stamp is exact, while T_SILENT is only when this loop noticed.
silent_stamp=$(grep -m1 "actor $ACTOR2_ID went silent" "$LOGS/scheduler.log" | awk '{print $1}')
DETECT_S=$(awk -v s="$silent_stamp" -v c="$(date -d "@${T_CUT%.*}" +%H:%M:%S).${T_CUT#*.}" '
  function sod(t, a) { split(t, a, ":"); return a[1] * 3600 + a[2] * 60 + a[3] }
  BEGIN { d = sod(s) - sod(c); if (d < -43200) d += 86400; printf "%.1f", d }')
log "check 2 passed: $ACTOR2_ID went silent $DETECT_S s after the cut (scheduler log $silent_stamp); job at 1 actor"

# --- check 3: the job still completes ------------------------------------------------------------------
T_DONE=""
deadline=$(( $(date +%s) + COMPLETE_TIMEOUT_S ))
last_report=0
while [ "$(date +%s)" -lt "$deadline" ]; do
  check_alive
  if poll; then
    case "$STATE" in
      succeeded) T_DONE=$(now); break ;;
      failed | cancelled) show; fail "the job ended $STATE" ;;
    esac
    if [ $(( $(date +%s) - last_report )) -ge 10 ]; then show; last_report=$(date +%s); fi
  fi
  sleep 1
done
[ -n "$T_DONE" ] || { show; fail "the job did not succeed within ${COMPLETE_TIMEOUT_S}s after the cut was detected"; }
show
[ "$STEPS" -ge "$BUDGET" ] || fail "the job succeeded with $STEPS env steps (budget $BUDGET)"
[ "$LEASES" -eq 1 ] || fail "the job was leased $LEASES times (the learner was never cut: expected 1)"
[ "$EXPIRATIONS" -eq 0 ] || fail "the job's lease expired $EXPIRATIONS time(s)"
log "check 3 passed: job $JOB succeeded, $STEPS env steps, 1 lease, no expiry"

# Traffic really crossed the veths: every host's veth sent and received data.
for h in "${HOSTS[@]}"; do
  tx=$(ip netns exec "${NS[$h]}" cat "/sys/class/net/${VETH_HOST[$h]}/statistics/tx_bytes")
  rx=$(ip netns exec "${NS[$h]}" cat "/sys/class/net/${VETH_HOST[$h]}/statistics/rx_bytes")
  log "  $h ${VETH_HOST[$h]}: tx $tx B, rx $rx B"
  if [ "$tx" -lt 10000 ] || [ "$rx" -lt 10000 ]; then fail "little or no DDS traffic on $h's veth"; fi
done

# --- timings -----------------------------------------------------------------------------------------
echo "================ netns_fleet timings ================"
timing() { printf '%-44s %s\n' "$1" "$2"; }
timing "processes started -> submit answered:" "$(elapsed "$T_PROCS" "$T_SUBMIT") s"
timing "processes started -> fleet joined, 2 actors:" "$(elapsed "$T_PROCS" "$T_JOINED") s"
timing "submit -> fleet joined, 2 actors:" "$(elapsed "$T_SUBMIT" "$T_JOINED") s"
timing "cut -> scheduler logs 'went silent':" "$DETECT_S s (lease ${LEASE_S} s; cut at $CUT_STEPS env steps)"
timing "cut -> status shows 1 actor:" "$(elapsed "$T_CUT" "$T_ONE") s"
timing "cut -> job succeeded:" "$(elapsed "$T_CUT" "$T_DONE") s"
timing "whole test:" "$(elapsed "$T_START") s"
echo "PASS: multihost netns fleet"
