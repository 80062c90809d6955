#!/usr/bin/env bash
# A study on a SLURM cluster: one grid point per array task (docs/studies.md).
#
#   activesusp sweep examples/demo.toml -o $STUDY --grid ... --list     # the points and their index
#   sbatch --array=0-5 examples/cluster/slurm_array.sh                   # 6 points, one task each
#   activesusp collect $STUDY                                            # the table, when they are done
#
# Rerunning the same sbatch line continues the study: completed points are skipped, points
# whose task was killed (time limit, preemption) resume from their checkpoints, failed ones
# are skipped (add --retry-failed to run them again). Tasks share the manifest safely (a lock).
#SBATCH --job-name=activesusp-study
#SBATCH --ntasks=1
#SBATCH --cpus-per-task=1
#SBATCH --time=24:00:00
#SBATCH --output=slurm-%A_%a.out
set -euo pipefail

STUDY=${STUDY:-runs/stripes_study}
SCENE=${SCENE:-examples/demo.toml}
# one thread per task: numba and BLAS would otherwise oversubscribe the node
export NUMBA_NUM_THREADS=1 OMP_NUM_THREADS=1 OPENBLAS_NUM_THREADS=1 MKL_NUM_THREADS=1

activesusp sweep "$SCENE" -o "$STUDY" \
    --grid interactions.active_torque.torque=20,60,110 \
    --grid system.phi=0.4,0.5 \
    --set system.n=3000 --set run.strain=100 \
    --analyze --index "$SLURM_ARRAY_TASK_ID"
