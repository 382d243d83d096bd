#!/usr/bin/env bash
# Runs `rover compare` (torque, speed, speed-sync) on seeded type-1 and type-2 terrains and a
# friction sweep, writing one JSON per run under results/. Tabulate with scripts/results_table.py.
# A comparison in which a mode does not finish (stuck before an obstacle: time_limit) is still
# written, with its outcomes; `rover compare` then exits non-zero and the script goes on.
#   scripts/head_to_head.sh [TYPE1_SEEDS] [TYPE2_SEEDS]      e.g. scripts/head_to_head.sh "1 2 3" "1 2"
set -euo pipefail
cd "$(dirname "$0")/.."
rover=${ROVER:-./target/release/rover}
[ -x "$rover" ] || cargo build --release  # ROVER=path runs a copy while the tree is rebuilt
out=results
mkdir -p "$out"
t1=${1:-"1 2 3 4 5 6 7 8 9 10"}
t2=${2:-"1 2 3 4 5"}
for s in $t1; do
    $rover compare --set terrain.kind=type1 --set terrain.seed="$s" --set stack.distance_m=2.0 \
        --set stack.prefix="h2h_t1_$s" --set recorder.path="\"$out/type1-$s.mcap\"" \
        --summary-json "$out/type1-$s.json" > "$out/type1-$s.txt" || echo "type1 seed $s: not every mode finished"
    echo "type1 seed $s done"
done
for s in $t2; do
    $rover compare --set terrain.kind=type2 --set terrain.seed="$s" --set stack.distance_m=3.5 \
        --set stack.prefix="h2h_t2_$s" --set recorder.path="\"$out/type2-$s.mcap\"" \
        --summary-json "$out/type2-$s.json" > "$out/type2-$s.txt" || echo "type2 seed $s: not every mode finished"
    echo "type2 seed $s done"
done
for mu in 0.4 0.5 0.6 0.7 0.8 0.9 1.0; do
    $rover compare --modes torque,speed,speed-sync --set terrain.kind=type1 --set terrain.seed=1 \
        --set stack.distance_m=2.0 --set terrain.friction="$mu" --set stack.prefix="h2h_mu_${mu/./_}" \
        --set recorder.path="\"$out/mu-$mu.mcap\"" --summary-json "$out/mu-$mu.json" > "$out/mu-$mu.txt" \
        || echo "friction $mu: not every mode finished"
    echo "friction $mu done"
done
