#!/usr/bin/env bash
# The study driver's resume demo (issue 14): 6 points run as two SLURM-style --index loops, one
# point killed with kill -9 after its first checkpoints, then --list and the same command over
# the whole study (skipped / resumed), then collect. Run from an empty scratch directory:
#   bash benchmarks/reliability/study_demo.sh > study_demo.out
SCENE=$(cd "$(dirname "$0")/../.." && pwd)/examples/demo.toml
set -u
S="--set system.n=150 --set run.strain=12 --set output.checkpoint_every=1 --set output.trajectory_every=0.5 --set output.log_every=0.05"
G="--grid interactions.active_torque.torque=0,20,-20 --grid system.phi=0.4,0.5"
A="activesusp sweep "$SCENE" -o demo_study $G $S --analyze --quiet"
echo "## --list before"; $A --list
echo "## loop 1: indices 0 1 2"; for i in 0 1 2; do $A --index $i | sed 's/^/   /'; done
echo "## loop 2: indices 3 4 5, index 4 killed with kill -9 after its first checkpoints"
$A --index 3 | sed 's/^/   /'
$A --index 4 > /dev/null 2>&1 & pid=$!
while [ ! -f demo_study/torque=-20_phi=0.4/checkpoint.npz ]; do sleep 0.2; done; sleep 0.5
kill -9 $(pgrep -P $pid) $pid 2>/dev/null; wait $pid 2>/dev/null
python -c "import json; d=json.load(open('demo_study/torque=-20_phi=0.4/summary.json')); print('   killed point: status', d['status'], 'strain', d['strain'])"
$A --index 5 | sed 's/^/   /'
echo "## --list after the kill"; $A --list
echo "## the same command over the whole study"; $A
echo "## collect"; activesusp collect demo_study; cut -d, -f1-4,7,9,10,11,12 demo_study/table.csv | head -7
