#!/usr/bin/env bash
# Issue 18 item 5: the convergence table of docs/MODEL.md §2c. Each row is one run of
# `epimech run` (Table 1 unless the extra --set arguments say otherwise), 3600 s after
# ablation with the stall watch off, printed as a markdown row.
#   examples/convergence/table.sh OUT_DIR OUTER ENERGY "RINGS…" "ALPHAS…" "CLOSURE_DTS…" [--set …]
set -euo pipefail
out=$1 outer=$2 energy=$3 rings=$4 alphas=$5 dts=$6
shift 6
bin=${EPIMECH:-target/release/epimech}
mkdir -p "$out"
for r in $rings; do for a in $alphas; do for dt in $dts; do
  d="$out/${outer}_${energy}_r${r}_a${a}_dt${dt}"
  "$bin" run --out "$d" --force --allow-large \
    --set boundary.outer="$outer" --set material.bar_energy="$energy" \
    --set tissue.rings="$r" --set tissue.boundary_arc_vertices="$a" \
    --set protocol.closure_dt="$dt" --set protocol.t_end=3600 --set protocol.stall_window=0 \
    --set output.movie=false --set output.pictures=false --set output.vtk=false \
    --set output.data_file= "$@" > "$d.log" 2>&1 || true
  # A(60 min): the last row at or before 3600 s after ablation (t_end may be later).
  a60=$(awk -F, 'NR > 1 && $2 != "precondition" && $1 + 0 <= 3600 { v = $4 } END { print v }' "$d/timeseries.csv")
  peak=$(sed -n 's/^peak recoil: \(.*\)/\1/p' "$d.log")
  closure=$(sed -n 's/^closure: \([^(]*\).*/\1/p' "$d.log")
  nrem=$(sed -n 's/^N_remodel: //p' "$d.log")
  steps=$(sed -n 's/^steps: \([0-9]*\), Newton iterations: \([0-9]*\)/\1 (\2 it.)/p' "$d.log")
  wall=$(sed -n 's/^wall time: //p' "$d.log")
  stop=$(grep -q '^stopped' "$d.log" && echo "STOP" || true)
  echo "| $outer | $energy | $r | $a | $dt | ${closure:-none} | $peak | $a60 | $nrem | $steps | $wall | $stop |"
done; done; done
