#!/usr/bin/env bash
# The factor tools over MPI processes (docs/scaling.md): for each tool that shares its work,
# at the marble's paper preset (128 x 128 points, K = 39, 286 MB of responses), one process
# without mpirun and P = 1, 2, 4 under mpirun, each process one thread (OMP_NUM_THREADS=1) so
# that P is the number of cores in use: the run's seconds, every process's peak resident
# memory, whether the model is the single process's bytes, and the machine's load (1-minute
# average) before and after; for nmf and knmf also the seconds per iteration, for svd-ga per
# fitness evaluation of its search. On a machine of C cores,
# only P <= C is a speed figure.
# Prints a Markdown table.
#
#   bench/scaling.sh [OUT]     (default out/scaling; about 10 minutes on 2 cores)
#   ONLY="nmf knmf" bench/scaling.sh   (those tools alone)
set -euo pipefail
cd "$(dirname "$0")/.."
OUT=${1:-out/scaling}
BIN=${BIN:-$PWD/build/bin}
MPIRUN=${MPIRUN:-mpirun}
PROCESSES=(1 2 4)
mkdir -p "$OUT"
command -v "$MPIRUN" > /dev/null \
  || { echo "scaling: error: no $MPIRUN; scripts/install-deps.sh installs openmpi-bin" >&2; exit 1; }
# The default transport: on one machine OpenMPI's shared memory with single-copy (CMA), which
# moves a large message while its sender computes on (docs/scaling.md: without it, a running
# sum waits for its sender's next MPI call). MPI_ARGS adds options, e.g. "--mca
# btl_vader_single_copy_mechanism none" to measure that.
read -ra mpi_args <<< "${MPI_ARGS:-}"
launch=("$MPIRUN" --oversubscribe --allow-run-as-root -x OMP_NUM_THREADS=1 "${mpi_args[@]}")

truth=$OUT/truth.h5
[[ -e $truth ]] || "$BIN/rig-sim" truth examples/materials/marble.json --preset paper -o "$truth" -q

# tool | its arguments after the responses
TOOLS=(
  "tsvd|--rank 29"
  "cluster|--clusters 2"
  "nmf|--terms 16 --iterations 12 --tolerance 0"
  "knmf|--terms 15 --start-iterations 4 --iterations 6 --tolerance 0"
  "svd-ga|--terms 5 --population 10 --generations 2 --refine 0"
)

# nmf's and knmf's seconds per iteration; svd-ga's search seconds per fitness evaluation.
per_iteration() {
  jq -r 'if .timing.seconds_per_iteration then .timing.seconds_per_iteration * 1000 | round / 1000
    elif .timing.search_seconds and .stats.evaluations > 1 then .timing.search_seconds / (.stats.evaluations - 1) * 1000 | round / 1000
    else "-" end' "$1"
}
echo "| tool | processes | seconds | s/iteration | peak memory per process (MB) | same model | load before, after | cores |"
echo "|---|---|---|---|---|---|---|---|"
for t in "${TOOLS[@]}"; do
  IFS='|' read -r tool args <<< "$t"
  [[ -z ${ONLY:-} || " $ONLY " == *" $tool "* ]] || continue
  read -ra extra <<< "$args"
  one=$OUT/$tool-one.h5
  # Removed first: a re-run that writes the same model keeps the old manifest, and its timing.
  rm -f "$one" "$one.json"
  load=$(cut -d' ' -f1 /proc/loadavg)
  OMP_NUM_THREADS=1 "$BIN/$tool" "$truth" "${extra[@]}" --threads 1 -o "$one" --overwrite -q
  echo "| $tool | 1 (no mpirun) | $(jq -r '.timing.seconds * 100 | round / 100' "$one.json") | $(per_iteration "$one.json") | $(jq -r '.timing.peak_rss_mb | round' "$one.json") | - | $load, $(cut -d' ' -f1 /proc/loadavg) | $(nproc) |"
  for p in "${PROCESSES[@]}"; do
    m=$OUT/$tool-$p.h5
    rm -f "$m" "$m.json"
    load=$(cut -d' ' -f1 /proc/loadavg)
    "${launch[@]}" -np "$p" "$BIN/$tool" "$truth" "${extra[@]}" --threads 1 -o "$m" --overwrite -q
    same=no
    cmp -s "$one" "$m" && same=yes
    peaks=$(jq -r '.timing.peak_rss_mb_per_process // [.timing.peak_rss_mb] | map(round) | join(", ")' "$m.json")
    echo "| $tool | $p | $(jq -r '.timing.seconds * 100 | round / 100' "$m.json") | $(per_iteration "$m.json") | $peaks | $same | $load, $(cut -d' ' -f1 /proc/loadavg) | $(nproc) |"
  done
done
