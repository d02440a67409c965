#!/usr/bin/env bash
# `map room` figures, one line a run: missions/survey.mis in each world for
# each seed, as `rover exec --sim` runs it. The binary is $ROVER (default
# this checkout's release build), so main's can run beside it:
#   ROVER=/work/main/target/release/rover scripts/map_room_table.sh 1 2 3
# Worlds: $WORLDS (default the plant and the seed room). $PROFILE: a robot
# profile file the survey runs with (as robots/nexus-2wd.yaml; default the
# built-in one), e.g. one with `lidar: { beyond_reliable_weight: 0.25 }`.
set -uo pipefail
cd "$(dirname "$0")/.."
rover="$(realpath "${ROVER:-target/release/rover}")"
worlds="${WORLDS:-maps/plant.world.yaml maps/seed-room.world.yaml}"
# The survey saves its map beside the bundles (../maps/survey.yaml): run it
# in a copy, so the checkout's maps/ gets no survey that `rover check`
# would then warn about, and its runs/ stays empty.
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
mkdir -p "$work/missions"
cp -r maps "$work/maps"
cp missions/survey.mis "$work/missions/"
if [ -n "${PROFILE:-}" ]; then
  mkdir -p "$work/robots"
  cp "$PROFILE" "$work/robots/nexus-2wd.yaml"
fi
cd "$work"
seeds=("$@")
[ ${#seeds[@]} -gt 0 ] || seeds=(1 2 3 4 5)
printf '%-6s %-10s %-9s %8s %8s %6s %9s %8s %8s %7s %7s %9s %12s\n' \
  seed world finished "map s" "dist m" bumps "pose err" "map err" "agree %" "seen %" "x real" "closures" "closure err"
for world in $worlds; do
  name=$(basename "$world" .world.yaml)
  for seed in "${seeds[@]}"; do
    out=$("$rover" exec missions/survey.mis --sim "$world" --seed "$seed" 2>&1)
    verdict=$(sed -nE 's/^mission "[^"]*" ([A-Za-z]+) after.*/\1/p' <<<"$out" | head -1)
    xrt=$(sed -nE 's/^mission .* s wall, ([0-9.]+)x\).*/\1/p' <<<"$out" | head -1)
    bumps=$(sed -nE 's/.*collisions ([0-9]+).*/\1/p' <<<"$out" | head -1)
    perr=$(sed -nE 's/.*max pose error ([0-9.]+) m.*/\1/p' <<<"$out" | head -1)
    maps=$(sed -nE 's/.*map room: .* scans in ([0-9.]+) s.*/\1/p' <<<"$out" | head -1)
    dist=$(sed -nE 's/.*map room: .* s over ([0-9.]+) m,.*/\1/p' <<<"$out" | head -1)
    # The saved map's poses after the last optimisation; absent on main.
    merr=$(sed -nE "s/.*the map's poses at most ([0-9.]+) m off.*/\1/p" <<<"$out" | head -1)
    agree=$(sed -nE 's/.* ([0-9.]+) % of cells agree.*/\1/p' <<<"$out" | head -1)
    # Of the cells a lidar can see (no wall interiors); absent on main.
    seen=$(sed -nE 's/.*\(([0-9.]+) % of those a lidar can see\).*/\1/p' <<<"$out" | head -1)
    # Accepted / tried; the tries are absent before 2026-12-18.
    closures=$(sed -nE 's/.* ([0-9]+) loop closures \(([0-9]+) tried.*/\1\/\2/p' <<<"$out" | head -1)
    # The worst closure in force against the truth, m/deg; absent before 2026-12-18.
    cerr=$(sed -nE 's/.*its closures at most ([0-9.]+) m and ([0-9.]+)° off.*/\1\/\2/p' <<<"$out" | head -1)
    printf '%-6s %-10s %-9s %8s %8s %6s %9s %8s %8s %7s %7s %9s %12s\n' "$seed" "$name" \
      "${verdict:-?}" "${maps:--}" "${dist:--}" "${bumps:--}" "${perr:--}" "${merr:--}" \
      "${agree:--}" "${seen:--}" "${xrt:--}" "${closures:--}" "${cerr:--}"
  done
done
