#!/usr/bin/env bash
# Rebuilds every sample scene from its boxes.json or generator arguments. The outputs are
# committed; running this again on the same Cairn gives the same bytes.
set -euo pipefail
cd "$(dirname "$0")/../scenes"
cairn=${CAIRN:-../target/release/cairn}

for boxes in */boxes.json; do
  dir=$(dirname "$boxes")
  "$cairn" build --boxes "$boxes" --out "$dir"
done

gen() { # name arrangement objects seed [extra flags]
  local name=$1 arrangement=$2 objects=$3 seed=$4
  shift 4
  "$cairn" generate --arrangement "$arrangement" --objects "$objects" --seed "$seed" --out "$name" "$@"
}
for seed in 1 2 3; do
  gen "shelved-$seed" shelved 7 "$seed"
  gen "stacked-$seed" stacked 7 "$seed"
  gen "random-$seed" random 7 "$seed"
done
gen shelved-disorganized shelved 8 4 --disorganized
gen stacked-disorganized stacked 8 4 --disorganized
# The scene the workbench opens when given none.
gen default stacked 8 8
