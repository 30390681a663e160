#!/bin/bash
# campaign.sh REF NEW N OUT: N rounds; each runs the c9p9 episode bench (ducct-bench --episodes, 20 s, seed 0)
# three times, alone on core 1 with a speed probe before each: REF, NEW, and NEW with the pre-calibration
# sampling noise (controller.mppi.noise_std=[0.2,0.4], REF's value). The order of the three rotates per round.
# JSON_DIR (default .) receives campaign_{ref,new,new02}_ROUND.json.
set -f  # the override's brackets are not a glob
REF=$1; NEW=$2; N=$3; OUT=$4; PY=${PY:-/work/main/.venv/bin/python}
HERE=$(cd $(dirname $0) && pwd); PROBE=${PROBE:-$HERE/../throughput-2026-12-21-r13/probe.py}; JSON=${JSON_DIR:-$HERE}
sides=(ref new new02)
for i in $(seq 1 $N); do
  for k in 0 1 2; do
    side=${sides[$(( (i + k) % 3 ))]}
    TREE=$NEW; EXTRA=""; [ $side = ref ] && TREE=$REF; [ $side = new02 ] && EXTRA="--override controller.mppi.noise_std=[0.2,0.4]"
    echo "$(date +%H:%M:%S) round=$i side=$side $(taskset -c 1 $PY $PROBE)" >> $OUT
    (cd $TREE && PYTHONPATH=$TREE taskset -c 1 $PY -m sim.harness.bench --episodes --controllers vanilla,dra,ducct \
       --scenarios c9p9 --sim-s 20 $EXTRA --json $JSON/campaign_${side}_${i}.json > /dev/null 2>&1)
  done
done
echo "$(date +%H:%M:%S) done" >> $OUT
