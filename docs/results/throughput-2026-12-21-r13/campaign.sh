#!/bin/bash
# campaign.sh OLD NEW N OUT: N rounds; each round runs the default ducct-bench --episodes of checkout OLD
# then NEW (which goes first alternates), alone on core 1, with a speed probe (probe.py) before each.
# The first campaign ran one checkout per round: the same with only one side.
OLD=$1; NEW=$2; N=$3; OUT=$4; PY=${PY:-python}  # PY: the venv interpreter (ours: /work/main/.venv/bin/python)
for i in $(seq $N); do
  if [ $((i % 2)) = 1 ]; then order="old new"; else order="new old"; fi
  for side in $order; do
    TREE=$OLD; [ $side = new ] && TREE=$NEW
    echo "$(date +%H:%M:%S) round=$i side=$side $(taskset -c 1 $PY $(dirname $0)/probe.py)" >> $OUT
    (cd $TREE && PYTHONPATH=$TREE taskset -c 1 $PY -m sim.harness.bench --episodes --json ${JSON_DIR:-/tmp}/camp2_${side}_${i}.json 2>&1 | grep -E "^ +(vanilla|dra|ducct) " | sed "s/^/round=$i side=$side /") >> $OUT
  done
done
echo "$(date +%H:%M:%S) done" >> $OUT
