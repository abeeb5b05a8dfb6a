#!/usr/bin/env bash
# deploy/slurm/detect_array.sh - daa detect and daa eval over a corpus as a Slurm job array:
# one array task per shard; each task runs its share of the manifest (input k goes to shard
# k % N), writing each input's result atomically under a name derived from it, and skipping
# inputs whose result exists, so a failed or preempted task is simply resubmitted. A last
# job (afterany: it also runs when some tasks failed, and then names the missing inputs)
# merges the per-input scores into one table and ROC.
#
#   sbatch --array=0-15 deploy/slurm/detect_array.sh LIST.txt RESULTS_DIR      (16 shards)
#   # then, once (or let the script submit it, see DAA_MERGE below):
#   daa eval --merge RESULTS_DIR/eval --manifest LIST.txt --json RESULTS_DIR/merged.json --roc RESULTS_DIR/roc.png
#
# LIST.txt: one input per line (video, image sequence or synth:...), optionally a tab and its
# truth JSON (data/labels format or daa synth's); inputs must be readable from every node.
# Rerun a failed shard:   sbatch --array=7 deploy/slurm/detect_array.sh LIST.txt RESULTS_DIR
# Environment: DAA (the daa tool, default: daa on PATH), DAA_METHOD (cascade), DAA_BACKEND
# (auto), DAA_DETECT_ARGS (more detect options), DAA_MERGE=1 (task 0 submits the merge job).
#SBATCH --job-name=daa-detect
#SBATCH --cpus-per-task=4
#SBATCH --mem=8G
#SBATCH --time=04:00:00
#SBATCH --requeue
#SBATCH --output=daa-detect-%A_%a.log
set -euo pipefail
manifest="${1:?usage: sbatch --array=0-(N-1) detect_array.sh LIST.txt RESULTS_DIR}"
results="${2:?usage: sbatch --array=0-(N-1) detect_array.sh LIST.txt RESULTS_DIR}"
daa="${DAA:-daa}"
# The shard count is the array's size; daa takes the index from SLURM_ARRAY_TASK_ID (minus
# SLURM_ARRAY_TASK_MIN, so --array=1-16 works too).
count="${SLURM_ARRAY_TASK_COUNT:?run as a job array: sbatch --array=0-(N-1) ...}"
export OMP_NUM_THREADS="${SLURM_CPUS_PER_TASK:-4}" HL_NUM_THREADS="${SLURM_CPUS_PER_TASK:-4}"

# shellcheck disable=SC2086  # DAA_DETECT_ARGS is a list of options
"$daa" detect --method "${DAA_METHOD:-cascade}" --backend "${DAA_BACKEND:-auto}" --quiet ${DAA_DETECT_ARGS:-} \
  --manifest "$manifest" --shard "$count" -o "$results/detections"
"$daa" eval --manifest "$manifest" --shard "$count" --detections "$results/detections" -o "$results/eval"

if [ "${DAA_MERGE:-0}" = 1 ] && [ "${SLURM_ARRAY_TASK_ID}" = "${SLURM_ARRAY_TASK_MIN:-0}" ]; then
  sbatch --dependency="afterany:${SLURM_ARRAY_JOB_ID}" --job-name=daa-merge --output=daa-merge-%j.log \
    --wrap="'$daa' eval --merge '$results/eval' --manifest '$manifest' --json '$results/merged.json' --roc '$results/roc.png' > '$results/merged.md'"
fi
