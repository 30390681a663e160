#!/bin/bash
# campaign_ref.sh REF HEAD N OUT: N rounds, each runs the c9p9 episode bench of checkout REF and of HEAD (which goes
# first alternates), alone on core 1, a speed probe before each; START=K begins at round K.
REF=$1; NEW=$2; N=$3; OUT=$4; PY=${PY:-/work/main/.venv/bin/python}; PROBE=${PROBE:-$(cd $(dirname $0)/.. && pwd)/throughput-2026-12-21-r13/probe.py}
for i in $(seq ${START:-1} $N); do
  if [ $((i % 2)) = 1 ]; then order="ref new"; else order="new ref"; fi
  for side in $order; do
    TREE=$REF; [ $side = new ] && TREE=$NEW
    echo "$(date +%H:%M:%S) round=$i side=$side $(taskset -c 1 $PY $PROBE)" >> $OUT
    (cd $TREE && PYTHONPATH=$TREE taskset -c 1 $PY -m sim.harness.bench --episodes --controllers vanilla,dra,ducct --scenarios c9p9 --sim-s 20 --json ${JSON_DIR:-/tmp}/campref_${side}_${i}.json 2>&1 | grep -E "^ +(vanilla|dra|ducct) " | sed "s/^/round=$i side=$side /") >> $OUT
  done
done
echo "$(date +%H:%M:%S) done" >> $OUT
