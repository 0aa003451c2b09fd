#!/usr/bin/env bash
# floors.sh must fail on a tree with a climbing and a crossing include, name both, and pass the
# same tree once they are gone (so the layout test cannot pass by checking nothing).
set -euo pipefail
here=$(cd "$(dirname "$0")" && pwd)
tree=$(mktemp -d)
trap 'rm -rf "$tree"' EXIT
mkdir -p "$tree/common/music" "$tree/actors/env" "$tree/learner" "$tree/scheduler"
printf '#include "common/status.h"\n#include "actors/env/task.h"\n' > "$tree/common/music/midi.cpp"
printf '#include "common/music/midi.h"\n#include "scheduler/store.h"\n' > "$tree/actors/env/task.cpp"
printf '#include "actors/env/task.h"\n#include "learner/droq.h"\n#include <torch/types.h>\n' > "$tree/learner/droq.cpp"
printf '#include "common/dds/bus.h"\n' > "$tree/scheduler/store.cpp"

set +e
out=$(bash "$here/floors.sh" "$tree")
rc=$?
set -e
echo "$out"
[ "$rc" -eq 1 ] || { echo "FAIL: floors.sh exited $rc on a tree with violations"; exit 1; }
grep -q '^common/music/midi.cpp:2: includes actors/env/task.h' <<<"$out" || { echo "FAIL: the climbing include is not named"; exit 1; }
grep -q '^actors/env/task.cpp:2: includes scheduler/store.h' <<<"$out" || { echo "FAIL: the crossing include is not named"; exit 1; }
[ "$(grep -c ': includes ' <<<"$out")" -eq 2 ] || { echo "FAIL: allowed includes were reported"; exit 1; }

sed -i '2d' "$tree/common/music/midi.cpp" "$tree/actors/env/task.cpp"
bash "$here/floors.sh" "$tree" || { echo "FAIL: floors.sh rejects a clean tree"; exit 1; }
echo "floors_catches: ok"
