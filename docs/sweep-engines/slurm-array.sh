#!/usr/bin/env bash
# A sweep as a Slurm job array, one shard per task, from the repository's root on a shared
# file system. Build once first (`cargo build --release --features lynx-hil/arrow`), then:
#   id=$(sbatch --parsable docs/sweep-engines/slurm-array.sh hil-test/sweeps/host_link_noise_seeds.toml)
#   sbatch --dependency=afterok:$id --wrap \
#       "target/release/lynx-hil sweep merge sweep-out/merged sweep-out/shard-*"
#SBATCH --job-name=lynx-sweep
#SBATCH --array=0-7
#SBATCH --cpus-per-task=4
#SBATCH --time=00:30:00
set -euo pipefail
sweep=${1:?usage: sbatch slurm-array.sh SWEEP.toml}
target/release/lynx-hil sweep "$sweep" \
    --shard "$SLURM_ARRAY_TASK_ID/$SLURM_ARRAY_TASK_COUNT" \
    --jobs "${SLURM_CPUS_PER_TASK:-1}" \
    --out "sweep-out/shard-$SLURM_ARRAY_TASK_ID"
