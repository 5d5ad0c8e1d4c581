#!/usr/bin/env bash
# Scenes for the learned segmentation: segment_scenes.sh CAIRN OUT FIRST LAST
# Scene i is rendered under one of the four sensor profiles, in one of the three arrangements,
# with 3 to 10 objects, every third one disorganized; all of it follows from i, so any range
# of i can be rendered apart (on several machines or cores) and the set stays the same.
set -euo pipefail
if [ $# -ne 4 ]; then
  echo "usage: $0 CAIRN OUT FIRST LAST" >&2
  exit 2
fi
cairn=$1 out=$2 first=$3 last=$4
sensors=(kinect structured-light active-stereo ideal structured-light active-stereo)
arrangements=(shelved stacked random shelved stacked)
mkdir -p "$out"
for i in $(seq "$first" "$last"); do
  [ -f "$out/$i/masks.png" ] && continue
  extra=()
  [ $((i % 3)) = 0 ] && extra+=(--disorganized)
  "$cairn" generate --arrangement "${arrangements[$((i % 5))]}" --objects $((3 + (i * 7) % 8)) \
    --seed $((100000 + i)) "${extra[@]}" --out "$out/$i" \
    --sensor "${sensors[$((i % 6))]}" --noise "$i" > /dev/null
done
