#!/usr/bin/env bash
# Submits a forcesweep sweep or Monte Carlo study to Slurm as a job array of N shards (`--shard I/N`), and their
# merge as one more job that starts only when every shard has succeeded (`--dependency=afterok`). The merged
# result is exactly what one unsplit run would have written.
#
# usage:  scripts/slurm-array.sh N OUT SUBCOMMAND [FLAGS…]
#   scripts/slurm-array.sh 16 results/study montecarlo --config study.toml
#   scripts/slurm-array.sh 8  results/six   sweep --arm paper:6 --target 1,3 --at 3:0.5 --grid 128 --fields none
#
# The shards go to OUT.shards/s0 … OUT.shards/s(N−1) (with the batch scripts and the jobs' logs), the merge
# writes OUT. It prints the job ids: the array's, then the merge's.
#
# Settings, as environment variables (all optional):
#   FORCESWEEP     the forcesweep binary                      (default: forcesweep on PATH)
#   PARTITION      sbatch --partition                         (default: the cluster's default partition)
#   TIME           sbatch --time, per shard, e.g. 02:00:00    (default: the partition's limit)
#   GPUS_PER_TASK  sbatch --gpus-per-task, e.g. 1             (default: none; shards then fall back to the CPU)
#   CPUS_PER_TASK  sbatch --cpus-per-task                     (default: 1)
#   SBATCH_EXTRA   further sbatch flags, e.g. "--account=abc --qos=long"
set -euo pipefail

if [ $# -lt 3 ]; then
  sed -n '2,20p' "$0" | sed 's/^# \{0,1\}//' >&2
  exit 1
fi
n=$1 out=$2 sub=$3
shift 3
case "$n" in '' | *[!0-9]* | 0) echo "error: N $n: a whole number of shards ≥ 1" >&2; exit 1 ;; esac
case "$sub" in sweep | montecarlo) ;; *) echo "error: SUBCOMMAND $sub: sweep or montecarlo" >&2; exit 1 ;; esac
command -v sbatch >/dev/null || { echo "error: sbatch not found: is this a Slurm login node?" >&2; exit 1; }
bin=${FORCESWEEP:-forcesweep}
bin=$(command -v "$bin") || { echo "error: FORCESWEEP ${FORCESWEEP:-forcesweep}: not found" >&2; exit 1; }

shards="$out.shards"
mkdir -p "$shards"
shards=$(cd "$shards" && pwd)
out_abs=$(cd "$(dirname "$out")" && pwd)/$(basename "$out")

opts=()
[ -n "${PARTITION:-}" ] && opts+=(--partition="$PARTITION")
[ -n "${TIME:-}" ] && opts+=(--time="$TIME")
[ -n "${GPUS_PER_TASK:-}" ] && opts+=(--gpus-per-task="$GPUS_PER_TASK")
opts+=(--cpus-per-task="${CPUS_PER_TASK:-1}")
# shellcheck disable=SC2206 # SBATCH_EXTRA is a list of flags by design
[ -n "${SBATCH_EXTRA:-}" ] && opts+=($SBATCH_EXTRA)

# the batch scripts, with the flags quoted as given
{
  echo '#!/usr/bin/env bash'
  printf 'exec %q %q' "$bin" "$sub"
  printf ' %q' "$@"
  printf ' --shard "$SLURM_ARRAY_TASK_ID/%s" --out %q/s"$SLURM_ARRAY_TASK_ID"\n' "$n" "$shards"
} >"$shards/shard.sh"
{
  echo '#!/usr/bin/env bash'
  printf 'exec %q merge' "$bin"
  for ((i = 0; i < n; i++)); do printf ' %q' "$shards/s$i"; done
  printf ' --out %q\n' "$out_abs"
} >"$shards/merge.sh"
chmod +x "$shards/shard.sh" "$shards/merge.sh"

array=$(sbatch --parsable "${opts[@]}" --job-name="forcesweep-$sub" --array="0-$((n - 1))" \
  --output="$shards/shard-%a.log" "$shards/shard.sh")
array=${array%%;*}
merge=$(sbatch --parsable --job-name="forcesweep-merge" --dependency="afterok:$array" \
  ${PARTITION:+--partition="$PARTITION"} --output="$shards/merge.log" "$shards/merge.sh")
merge=${merge%%;*}
echo "$array $merge"
