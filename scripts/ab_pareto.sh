#!/bin/bash
# usage: ab.sh N binA binB ... : alternate the binaries N rounds; print each wall time and medians
n=$1; shift
declare -A times
for r in $(seq 1 $n); do
  for b in "$@"; do
    s=$(date +%s.%N)
    $b pareto --quiet --no-figures --out /tmp/ab-out --force >/dev/null 2>&1
    e=$(date +%s.%N)
    t=$(echo "$e - $s" | bc)
    times[$b]="${times[$b]} $t"
  done
done
for b in "$@"; do
  med=$(echo ${times[$b]} | tr ' ' '\n' | sort -g | awk '{a[NR]=$1} END{print a[int((NR+1)/2)]}')
  echo "$b: median $med s of [${times[$b]} ]"
done
