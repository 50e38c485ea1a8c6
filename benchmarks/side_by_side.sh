#!/usr/bin/env bash
# The surrogate, optimiser and link benchmarks for two source trees, one after the other in one
# session, so that a change's before and after meet the same machine load.
#   bash benchmarks/side_by_side.sh BASE_TREE [OUT_DIR]
# BASE_TREE: e.g. `git archive 3ab542b | tar -x -C /tmp/base` (the other tree is this checkout).
set -u
base=${1:?usage: side_by_side.sh BASE_TREE [OUT_DIR]}
out=${2:-/tmp/side_by_side}
here=$(cd "$(dirname "$0")/.." && pwd)
py=${PYTHON:-python}
mkdir -p "$out"
uptime > "$out/load_start.txt"
for tree in "base:$base" "head:$here"; do
    label=${tree%%:*}; dir=${tree#*:}
    (cd "$dir" && PYTHONPATH=$dir $py benchmarks/surrogate_vs_floris.py --no-write --repeat 5) \
        > "$out/surrogate_$label.txt" 2>&1
    (cd "$dir" && PYTHONPATH=$dir $py benchmarks/optimizer_vs_floris.py --skip-large --repeats 5 \
        --floris-repeats 1) > "$out/optimizer_$label.txt" 2>&1
    (cd "$dir" && PYTHONPATH=$dir $py benchmarks/link_latency.py --turbines 9 100) \
        > "$out/link_$label.txt" 2>&1
done
uptime > "$out/load_end.txt"
echo "results in $out"
