#!/usr/bin/env bash
# The floors, for #include lines (cmake/floors.cmake checks the same rule for links):
#
#   floor 0  common/
#   floor 1  actors/  scheduler/
#   floor 2  collector/  learner/
#   floor 3  deploy/   fleet orchestration
#   floor 4  cli/      the front door: the table of every room's commands
#
# A product source may include headers of its own room and of lower floors only: never a higher
# floor, and never another room on its own floor (a piece two rooms need moves down to common/).
# Tests are outside the rule: a fleet test uses every floor.
#
# usage: floors.sh [ROOT]   (default: the repository). Prints every violation; exits 1 if any.
set -euo pipefail
root=${1:-$(cd "$(dirname "$0")/../.." && pwd)}
cd "$root"

floor_of() {
  case "$1" in
    common) echo 0 ;;
    actors | scheduler) echo 1 ;;
    collector | learner) echo 2 ;;
    deploy) echo 3 ;;
    cli) echo 4 ;;
    *) echo "" ;;
  esac
}

violations=0
checked=0
while IFS= read -r -d '' file; do
  room=${file%%/*}
  floor=$(floor_of "$room")
  [ -n "$floor" ] || continue
  checked=$((checked + 1))
  while IFS=: read -r line target; do
    target_room=${target%%/*}
    target_floor=$(floor_of "$target_room")
    [ -n "$target_floor" ] || continue  # generated headers, vendor headers
    if [ "$target_room" != "$room" ] && [ "$target_floor" -ge "$floor" ]; then
      echo "$file:$line: includes $target (floor $target_floor, $target_room/) from floor $floor ($room/)"
      violations=$((violations + 1))
    fi
  done < <(grep -n -o -E '^[[:space:]]*#[[:space:]]*include[[:space:]]*"[^"]+"' "$file" |
           sed -E 's/^([0-9]+):.*"([^"]+)"/\1:\2/')
done < <(find common actors scheduler collector learner deploy cli -type f \( -name '*.h' -o -name '*.cpp' \) -print0 2>/dev/null)

if [ "$checked" -eq 0 ]; then
  echo "floors: no sources found under $root"
  exit 1
fi
if [ "$violations" -gt 0 ]; then
  echo "floors: $violations include(s) climb or cross a floor ($checked files checked)"
  exit 1
fi
echo "floors: $checked files, no include climbs or crosses a floor"
