#!/bin/bash
# cannula batch as a Slurm job array: array task I plans shard I/N of a
# manifest and writes RESULTS/shard-I.jsonl (docs/batch.md, "Beyond one
# machine"). Submit from the folder the relative paths below are relative to:
#
#   sbatch scripts/batch.slurm                      # tasks 0..9 of N = 10
#   CANNULA_SHARDS=3 sbatch --array=0-2 scripts/batch.slurm
#   CANNULA_RESUME=1 sbatch --array=4 scripts/batch.slurm   # rerun a killed task
#
# Settings, from the environment of sbatch (which the job inherits):
#   CANNULA_MANIFEST    the manifest (default scenes/manifest.txt)
#   CANNULA_RESULTS     the output folder (default results)
#   CANNULA_SHARDS      N, the number of shards (default 10); the same for
#                       every submission of a run, however many tasks it has
#   CANNULA             the cannula executable (default: cannula on PATH;
#                       Slurm runs a copy of this script, so it cannot be
#                       found beside it)
#   CANNULA_TIME_LIMIT  --time-limit, seconds per target (default 600)
#   CANNULA_RESUME=1    adds --resume: keeps the rows the task wrote before
#                       it was killed and plans only the rest
# sbatch options (--array, --cpus-per-task, --time, --output) override the
# #SBATCH lines below; --threads is the task's --cpus-per-task.
#SBATCH --job-name=cannula
#SBATCH --array=0-9
#SBATCH --cpus-per-task=4
#SBATCH --time=02:00:00
set -euo pipefail
manifest=${CANNULA_MANIFEST:-scenes/manifest.txt}
results=${CANNULA_RESULTS:-results}
shards=${CANNULA_SHARDS:-10}
cannula=${CANNULA:-cannula}
task=${SLURM_ARRAY_TASK_ID:?batch.slurm runs as a Slurm array task (sbatch --array=...)}
if [ "$task" -ge "$shards" ]; then
  echo "batch.slurm: array task $task is not a shard of CANNULA_SHARDS=$shards" >&2
  exit 2
fi
resume=()
[ "${CANNULA_RESUME:-0}" = 1 ] && resume=(--resume)
mkdir -p "$results"
exec "$cannula" batch --manifest "$manifest" --threads "${SLURM_CPUS_PER_TASK:-1}" \
  --shard "$task/$shards" --time-limit "${CANNULA_TIME_LIMIT:-600}" "${resume[@]}" \
  -o "$results/shard-$task.jsonl"
