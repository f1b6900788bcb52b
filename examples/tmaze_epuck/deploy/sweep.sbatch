#!/usr/bin/env bash
# The capacity sweep as a Slurm job array: each array task runs one shard (the shard
# index and count come from SLURM_ARRAY_TASK_ID / SLURM_ARRAY_TASK_COUNT) and appends its
# trials to $RESQ_OUT/trials-<I>.jsonl. A preempted or failed task can simply be
# resubmitted: it skips the trials already recorded.
#
#   cargo build --release --example tmaze_epuck          # once, on a shared filesystem
#   sbatch --array=0-7 examples/tmaze_epuck/deploy/sweep.sbatch
#   target/release/examples/tmaze_epuck merge --out target/tmaze_sweep   # when all are done
#
# Settings (environment, exported to the job by sbatch):
#   RESQ_BIN         the built example      [target/release/examples/tmaze_epuck]
#   RESQ_OUT         output directory       [target/tmaze_sweep]
#   RESQ_SWEEP_ARGS  extra sweep arguments, e.g. "--quick" or "--units 100,400 --seeds 3"
#
#SBATCH --job-name=resq-sweep
#SBATCH --array=0-7
#SBATCH --cpus-per-task=2
#SBATCH --output=resq-sweep-%A_%a.out
set -euo pipefail
bin=${RESQ_BIN:-target/release/examples/tmaze_epuck}
out=${RESQ_OUT:-target/tmaze_sweep}
# shellcheck disable=SC2086 # RESQ_SWEEP_ARGS is a list of arguments
exec "$bin" sweep --out "$out" --threads "${SLURM_CPUS_PER_TASK:-1}" --quiet ${RESQ_SWEEP_ARGS:-}
