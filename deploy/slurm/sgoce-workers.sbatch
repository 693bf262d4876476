#!/bin/bash
# Workers for a coordinator elsewhere, on a Slurm allocation: a router on the first node,
# one worker per node with one slot per allocated CPU. Submit with:
#   sbatch --nodes=8 --cpus-per-task=32 deploy/slurm/sgoce-workers.sbatch RUN
# then, on the machine that owns the run (it must reach the first node on port 7447):
#   sgoce evolve EXP.toml --run RUN --workers 0 --connect tcp/<first-node>:7447
# The job prints the router's endpoint into its output. Cancelling the job (scancel)
# sends SIGTERM: workers hand their work back and the coordinator re-issues it.
#SBATCH --job-name=sgoce-workers
#SBATCH --ntasks-per-node=1
#SBATCH --time=12:00:00
#SBATCH --signal=TERM@60
set -euo pipefail
RUN=${1:?usage: sbatch sgoce-workers.sbatch RUN [ROUTER_PORT]}
PORT=${2:-7447}
SGOCE=${SGOCE:-$HOME/sgoce-dist/.venv/bin/sgoce}
ROUTER_NODE=$(scontrol show hostnames "$SLURM_JOB_NODELIST" | head -n 1)
ROUTER="tcp/${ROUTER_NODE}:${PORT}"
echo "router: ${ROUTER}; connect the coordinator with: --connect ${ROUTER} --run ${RUN}"
srun --nodes=1 --ntasks=1 --nodelist="$ROUTER_NODE" --overlap \
    "$SGOCE" router --listen "tcp/0.0.0.0:${PORT}" &
ROUTER_PID=$!
srun --ntasks-per-node=1 --kill-on-bad-exit=0 \
    "$SGOCE" worker --connect "$ROUTER" --run "$RUN" --slots "${SLURM_CPUS_PER_TASK:-1}" \
    --drain-s 30 &
WORKERS_PID=$!
trap 'kill -TERM $WORKERS_PID $ROUTER_PID 2>/dev/null; wait' TERM INT
wait $WORKERS_PID
kill -TERM $ROUTER_PID 2>/dev/null || true
wait
