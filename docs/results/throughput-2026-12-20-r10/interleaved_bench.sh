#!/bin/bash
# interleaved_bench.sh ROUNDS OUT: interleaved back-to-back episodes bench of ref (705a8ef), s7 (44db7ea), now (f00bc7c) on c9p9 20 s
R=$1; OUT=$2; : > $OUT
run() { # tree ctrl compile
  local d=/tmp/wt_$1 ov=""
  [ "$3" = 1 ] && ov="--override controller.compile=true"
  local line=$(cd $d && PYTHONPATH=$d /work/main/.venv/bin/python -m sim.harness.bench --episodes --controllers $2 --scenarios c9p9 --sim-s 20 --json /tmp/fb_$1_$2_$3.json $ov 2>/dev/null | grep -E "^ +$2 ")
  echo "$(date +%T) $1 $2 compile=$3 $line" >> $OUT
}
for r in $(seq $R); do
  for c in vanilla dra ducct; do
    trees="ref s7 now"; [ $((r % 2)) = 0 ] && trees="now s7 ref"
    for t in $trees; do
      run $t $c 0
      [ $t != ref ] && run $t $c 1
    done
  done
done
echo DONE >> $OUT
