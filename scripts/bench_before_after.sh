#!/bin/bash
# `rover bench` of missions/survey.mis for two or more rover binaries, side
# by side in one run (the machine's speed varies, so only figures from the
# same run compare): each world, then each binary in turn, two rounds.
#   scripts/bench_before_after.sh BEFORE_ROVER AFTER_ROVER
# Each line: sim s, then wall s and x real time with no camera, then as
# `exec` runs it (floor frames while driving). Seed $SEED (default 1),
# worlds $WORLDS (default the plant and the seed room).
set -eu
cd "$(dirname "$0")/.."
seed="${SEED:-1}"
worlds="${WORLDS:-maps/plant.world.yaml maps/seed-room.world.yaml}"
# `rover bench` keeps its runs and maps in a scratch folder; the copy keeps
# the checkout's maps/ out of reach all the same.
work=$(mktemp -d)
trap 'rm -rf "$work"' EXIT
cp -r maps missions "$work/"
bins=()
for b in "$@"; do bins+=("$(realpath "$b")"); done
cd "$work"
for round in 1 2; do
  for world in $worlds; do
    for b in "${bins[@]}"; do
      line=$("$b" bench missions/survey.mis --sim "$world" --seed "$seed" 2>&1 |
        grep '^missions/survey.mis' | sed 's/^missions\/survey.mis *//')
      printf 'round %s  %-10s %-34s %s\n' "$round" "$(basename "$world" .world.yaml)" "$b" "$line"
    done
  done
done
