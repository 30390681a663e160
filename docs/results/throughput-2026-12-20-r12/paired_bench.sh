#!/bin/bash
# ab_pair.sh N CTRLS [OLD NEW]: per round and controller, run OLD and NEW at the same time on the two cores
# (taskset), then again with the cores swapped, so both see the same moments of the VM
N=$1; CTRLS=$2; OLD=${3:-/tmp/wt_head}; NEW=${4:-/tmp/wt_new}
run() { (cd $2 && PYTHONPATH=$2 taskset -c $3 /work/main/.venv/bin/python -m sim.harness.bench --episodes --controllers $1 --scenarios c9p9 --sim-s 20 $EXTRA 2>&1 | grep -E "^ +$1 "); }
for i in $(seq $N); do
  for c in ${CTRLS//,/ }; do
    for swap in 0 1; do
      co=$swap; cn=$((1 - swap))
      run $c $OLD $co > /tmp/_old.txt & run $c $NEW $cn > /tmp/_new.txt & wait
      echo "$(date +%H:%M:%S) round=$i swap=$swap before $(cat /tmp/_old.txt)"
      echo "$(date +%H:%M:%S) round=$i swap=$swap after $(cat /tmp/_new.txt)"
    done
  done
done
