#!/usr/bin/env bash
# CI check on a real scheduler: starts the one-node Slurm cluster, submits the --quick
# sweep as a 3-task job array with the shipped sbatch script (sbatch --wait), merges the
# shards, and requires the result to equal the same sweep run in one process. Run as
# root from the repository root. Prints the seconds it took.
set -euo pipefail
started=$(date +%s)
deploy=examples/tmaze_epuck/deploy
"$deploy/start-local-slurm.sh"
cargo build --quiet --example tmaze_epuck
bin=$PWD/target/debug/examples/tmaze_epuck
work=$(mktemp -d "$PWD/target/slurm-ci.XXXXXX")
# Bounded: a job array that never leaves the queue (a node that stays down) fails the
# check instead of holding CI until its own limit.
RESQ_BIN=$bin RESQ_OUT=$work/sharded RESQ_SWEEP_ARGS=--quick \
    timeout 900 sbatch --wait --array=0-2 --cpus-per-task=1 --chdir="$work" "$deploy/sweep.sbatch"
"$bin" merge --out "$work/sharded"
"$bin" sweep --quick --quiet --out "$work/single" >/dev/null
"$bin" merge --out "$work/sharded" --same-as "$work/single"
rm -rf "$work"
echo "slurm-ci: job array merged equal to the one-process sweep in $(( $(date +%s) - started )) s"
