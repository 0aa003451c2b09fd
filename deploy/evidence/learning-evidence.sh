#!/usr/bin/env bash
# Learning evidence: trains built-in clips under several conditions and seeds with `pianola train`,
# each run for a fixed wall time, and writes the learning curves as CSV and PNG (drawn by
# `pianola plot`; no Python). Not part of CI: about two hours on a 2-core machine with the defaults.
#
#   deploy/evidence/learning-evidence.sh [--out DIR] [--pianola BIN] [--minutes M] [--parallel P]
#        [--clips "NAME ..."] [--seeds "1 2 3"] [--conditions "ot none"]
#
# A condition is a name with its train flags, from this table (add one line to add a condition):
#   ot        --reward ot                           (OT fingering reward, the default ratio)
#   none      --reward none                         (no fingering term)
#   ratio1    --set droq.updates_per_step=1         (held at 1 update per env step)
#   ratio0.25 --set droq.updates_per_step=0.25
#   ratio0.1  --set droq.updates_per_step=0.1
#   free      --set learner.collection=unthrottled  (actors never held: as fast as they step)
# Runs go P at a time (default 1); each run has one actor. The benchmark's BLAS settings are the
# user's: this script unsets OPENBLAS_CORETYPE and OPENBLAS_L2_SIZE.
#
# Output in DIR: runs.csv (run,clip,condition,seed,wall_s,env_steps,updates,updates_per_env_step,
# eval_f1,best_eval_f1,cpu_s,core_h), summary.csv (per run: the last row), f1_vs_steps.png,
# f1_vs_wall.png, f1_vs_core_hours.png, machine.txt, and each run's directory with its logs.
set -euo pipefail
unset OPENBLAS_CORETYPE OPENBLAS_L2_SIZE

out=evidence-out
pianola=""
minutes=18
parallel=1
clips="c_major_scale_right"
seeds="1 2 3"
conditions="ot none"
while [[ $# -gt 0 ]]; do
  case "$1" in
    --out) out="$2"; shift 2 ;;
    --pianola) pianola="$2"; shift 2 ;;
    --minutes) minutes="$2"; shift 2 ;;
    --parallel) parallel="$2"; shift 2 ;;
    --clips) clips="$2"; shift 2 ;;
    --seeds) seeds="$2"; shift 2 ;;
    --conditions) conditions="$2"; shift 2 ;;
    -h|--help) sed -n '2,22p' "$0"; exit 0 ;;
    *) echo "learning-evidence: unknown argument '$1' (see --help)" >&2; exit 2 ;;
  esac
done
if [[ -z "$pianola" ]]; then
  pianola="$(command -v pianola || true)"
  [[ -z "$pianola" && -x build/default/cli/pianola ]] && pianola="$PWD/build/default/cli/pianola"
  [[ -z "$pianola" && -x build/ci/cli/pianola ]] && pianola="$PWD/build/ci/cli/pianola"
fi
[[ -x "$pianola" ]] || { echo "learning-evidence: no pianola binary (pass --pianola BIN)" >&2; exit 2; }

condition_flags() {
  case "$1" in
    ot) echo "--reward ot" ;;
    none) echo "--reward none" ;;
    ratio1) echo "--set droq.updates_per_step=1" ;;
    ratio0.25) echo "--set droq.updates_per_step=0.25" ;;
    ratio0.1) echo "--set droq.updates_per_step=0.1" ;;
    free) echo "--set learner.collection=unthrottled" ;;
    *) echo "learning-evidence: unknown condition '$1' (see --help)" >&2; return 2 ;;
  esac
}
for c in $conditions; do condition_flags "$c" >/dev/null; done

mkdir -p "$out"
{
  echo "date: $(date -u +%Y-%m-%dT%H:%M:%SZ)"
  echo "cpu: $(grep -m1 'model name' /proc/cpuinfo | cut -d: -f2- | sed 's/^ //') ($(nproc) cores)"
  echo "minutes per run: $minutes, parallel: $parallel, clips: $clips, seeds: $seeds, conditions: $conditions"
  echo "pianola: $pianola"
} > "$out/machine.txt"

domain=40
run_one() {  # clip condition seed domain
  local clip=$1 cond=$2 seed=$3 dom=$4
  local name="${clip}-${cond}-s${seed}" dir="$out/runs/${clip}-${cond}-s${seed}"
  rm -rf "$dir"; mkdir -p "$dir"
  # shellcheck disable=SC2046
  timeout -s INT "$((minutes * 60))" "$pianola" train --builtin "$clip" --out "$dir/ckpt" --actors 1 \
    --steps 1000000000 --seed "$seed" $(condition_flags "$cond") --progress-csv "$dir/progress.csv" \
    --domain "$dom" > "$dir/report.json" 2> "$dir/train.log" || true
  echo "learning-evidence: $name done ($(tail -n1 "$dir/progress.csv" 2>/dev/null))" >&2
}

jobs_running=0
for clip in $clips; do
  for seed in $seeds; do
    for cond in $conditions; do
      domain=$((domain + 1))
      run_one "$clip" "$cond" "$seed" "$domain" &
      jobs_running=$((jobs_running + 1))
      if (( jobs_running >= parallel )); then wait -n; jobs_running=$((jobs_running - 1)); fi
    done
  done
done
wait

# One CSV of every run's rows, and a summary of each run's last row.
echo "run,clip,condition,seed,wall_s,env_steps,updates,updates_per_env_step,eval_f1,best_eval_f1,cpu_s,core_h" > "$out/runs.csv"
echo "run,clip,condition,seed,wall_s,env_steps,updates,updates_per_env_step,eval_f1,best_eval_f1,cpu_s,core_h" > "$out/summary.csv"
for clip in $clips; do
  for seed in $seeds; do
    for cond in $conditions; do
      f="$out/runs/${clip}-${cond}-s${seed}/progress.csv"
      [[ -s "$f" ]] || continue
      tail -n +2 "$f" | awk -F, -v r="${clip}-${cond}-s${seed}" -v c="$clip" -v k="$cond" -v s="$seed" \
        'NF >= 8 { printf "%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%s,%.5f\n", r, c, k, s, $1, $2, $3, $4, $5, $6, $7, $7 / 3600 }' \
        > "$f.rows"
      cat "$f.rows" >> "$out/runs.csv"
      tail -n1 "$f.rows" >> "$out/summary.csv"
      rm -f "$f.rows"
    done
  done
done
"$pianola" plot --csv "$out/runs.csv" --x env_steps --y best_eval_f1 --series run --group condition \
  --ymin 0 --ymax 1 --title "Best eval F1 vs env steps ($clips)" --xlabel "env steps" --ylabel "best eval F1" \
  --out "$out/f1_vs_steps.png"
"$pianola" plot --csv "$out/runs.csv" --x wall_s --y best_eval_f1 --series run --group condition \
  --ymin 0 --ymax 1 --title "Best eval F1 vs wall time ($clips)" --xlabel "wall time (s)" --ylabel "best eval F1" \
  --out "$out/f1_vs_wall.png"
"$pianola" plot --csv "$out/runs.csv" --x core_h --y best_eval_f1 --series run --group condition \
  --ymin 0 --ymax 1 --title "Best eval F1 vs CPU core-hours ($clips)" --xlabel "core-hours (learner + actor CPU)" \
  --ylabel "best eval F1" --out "$out/f1_vs_core_hours.png"
echo "learning-evidence: wrote $out/runs.csv, $out/summary.csv and three PNGs" >&2
column -s, -t "$out/summary.csv" >&2 || cat "$out/summary.csv" >&2
