#!/bin/bash
#SBATCH --job-name=mvcap-study01
#SBATCH --partition=cpu
#SBATCH --nodes=4
#SBATCH --ntasks-per-node=1
#SBATCH --cpus-per-task=32
#SBATCH --mem=64G
#SBATCH --time=08:00:00
#SBATCH --output=mvcap-study01-%j.log
set -euo pipefail
STUDY=${STUDY:-/shared/study01}                      # a session folder or a CSV manifest
OUT=${OUT:-/shared/study01_mvcap}                    # on the shared filesystem
IFACE=${IFACE:-ib0}                                  # the network between the nodes (ip -br addr): ib0, eth0, ...
source "${VENV:-/shared/venvs/mvcap}/bin/activate"   # pip install 'mvcap[cluster]'
export MVCAP_HOME=${MVCAP_HOME:-/shared/mvcap-home}  # the detector's model files, fetched once (mvcap models fetch)
mkdir -p "$OUT"
SCHED=$OUT/.mvcap-dask-$SLURM_JOB_ID.json            # where the nodes find the scheduler
trap 'kill $(jobs -p) 2>/dev/null; rm -f "$SCHED"' EXIT  # the scheduler and workers end with the batch
dask scheduler --scheduler-file "$SCHED" --interface "$IFACE" --no-dashboard &
while [ ! -s "$SCHED" ]; do sleep 1; done
# one Dask worker per node, 32 trials at once per node (1 thread each, 2 GB each)
srun --ntasks="$SLURM_NNODES" --ntasks-per-node=1 \
     dask worker --scheduler-file "$SCHED" --interface "$IFACE" --nthreads "$SLURM_CPUS_PER_TASK" \
     --memory-limit 60GB --no-dashboard &
ADDRESS=$(python -c "import json, sys; print(json.load(open(sys.argv[1]))['address'])" "$SCHED")
mvcap batch "$STUDY" -o "$OUT" --scheduler "$ADDRESS" --threads 1
