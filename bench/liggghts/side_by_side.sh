#!/usr/bin/env bash
# The five-plane settled bed (shared/reference/liggghts-bed), LIGGGHTS 3.8 against
# dem-core on the same machine in the same minutes: ROUNDS interleaved rounds of
# LIGGGHTS on 1 and 2 MPI ranks and dem-core on 1 and 2 threads, booking the contacts'
# dissipation (its default) and not (`DEM_TRACK_DISSIPATION=0`, as the LIGGGHTS deck,
# which computes no energy budget), and neither booking it nor predicting the dashpots'
# velocities (also `DEM_PREDICT_VELOCITIES=0`: the half-step velocities, as LIGGGHTS
# takes them; "lean" below), each a whole timed run
# in its own process (5,000 warm-up steps, then 20,000 timed steps at dt = 2e-6 s, as
# bed_timed.in), peak memory by /usr/bin/time -v. Optional, never in CI.
#
#   bench/liggghts/build.sh              # once: builds target/liggghts/lmp_bench
#   bench/liggghts/side_by_side.sh [ROUNDS]   # default 3 rounds
#
# LMP: the LIGGGHTS binary (default target/liggghts/lmp_bench); DECKS: the folder of
# settle.in and bed_timed.in (default ../shared/reference/liggghts-bed); OUT: where the
# logs and the summary go (default target/side-by-side); WARM, STEPS: the deck's
# nwarm and ntime.
#
# Memory per particle is the growth of peak RSS from a 3 x 3 x 28 bed (252 spheres) to
# the 20,412-sphere bed, for both codes: what a larger model costs, without the fixed
# size of either binary.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
rounds=${1:-3}
lmp=${LMP:-$root/target/liggghts/lmp_bench}
decks=${DECKS:-$root/../shared/reference/liggghts-bed}
out=${OUT:-$root/target/side-by-side}
warm=${WARM:-5000}
steps=${STEPS:-20000}
[ -x "$lmp" ] || { echo "error: no LIGGGHTS binary at $lmp: run bench/liggghts/build.sh first, or set LMP" >&2; exit 1; }
[ -f "$decks/bed_timed.in" ] || { echo "error: no bed_timed.in in $decks: set DECKS" >&2; exit 1; }
mkdir -p "$out"
out=$(cd "$out" && pwd)
(cd "$root" && cargo build --release --quiet -p dem-geometry --example liggghts_bed_run)
ours=$root/target/release/examples/liggghts_bed_run
as_root=()
[ "$(id -u)" = 0 ] && as_root=(--allow-run-as-root)
mpi=(mpirun "${as_root[@]}" --bind-to core -np)

# Wall half-width of an NX bed, as settle.in computes it.
half() { python3 -c "print(($1 + 1) * 0.0021 / 2.0 + 0.0001)"; }

# Settle each size once for LIGGGHTS (dem-core settles and caches its own on first use).
cd "$out"
for nx in 27 3; do
  if [ ! -f "settled_$nx.restart" ]; then
    echo "settling the $nx x $nx x 28 bed in LIGGGHTS (30,000 steps)"
    "${mpi[@]}" 1 "$lmp" -in "$decks/settle.in" -var NX "$nx" -var out "settled_$nx.restart" -log "settle_$nx.log" > /dev/null
  fi
  "$ours" 1 0 1 "$nx" 28 > /dev/null
done

# One run: NAME CODE (liggghts|dem-core|dem-core-untracked|dem-core-lean) CORES NX; appends "name seconds rate rss_kb" to runs.txt.
run() {
  local name=$1 code=$2 cores=$3 nx=$4 log="$out/$1.log"
  if [ "$code" = liggghts ]; then
    local split=(-var PX 1 -var PY 1 -var PZ 1)
    [ "$cores" = 2 ] && split=(-var PX 2 -var PY 1 -var PZ 1)
    /usr/bin/time -v -o "$log.time" "${mpi[@]}" "$cores" "$lmp" -in "$decks/bed_timed.in" -var rst "settled_$nx.restart" \
      -var L "$(half "$nx")" -var nwarm "$warm" -var ntime "$steps" "${split[@]}" -log "$log" > /dev/null
    # The loop time of the run between the TIMED_BLOCK markers.
    read -r seconds atoms < <(awk '/TIMED_BLOCK_START/ {t = 1} t && /^Loop time/ {print $4, $12; exit}' "$log")
  else
    local track=1 predict=1
    [ "$code" != dem-core ] && track=0
    [ "$code" = dem-core-lean ] && predict=0
    DEM_TRACK_DISSIPATION=$track DEM_PREDICT_VELOCITIES=$predict /usr/bin/time -v -o "$log.time" "$ours" "$cores" "$warm" "$steps" "$nx" 28 > "$log"
    read -r seconds atoms < <(sed -E 's/.* ([0-9]+) particles, [0-9]+ steps in ([0-9.]+) s.*/\2 \1/' "$log")
  fi
  # LIGGGHTS's peak is that of one rank (mpirun is the parent; time reports the largest
  # child); both codes' two-core runs are reported as measured.
  local rss
  rss=$(awk -F: '/Maximum resident set size/ {gsub(/ /, "", $2); print $2}' "$log.time")
  echo "$name $code $cores $nx $seconds $atoms $rss" >> "$out/runs.txt"
  printf '%-15s %8.2f s  %6.3f million particle-steps/s  peak RSS %6.1f MB\n' "$name" "$seconds" \
    "$(python3 -c "print($atoms * $steps / $seconds / 1e6)")" "$(python3 -c "print($rss / 1024)")"
}

: > "$out/runs.txt"
echo "host: $("$ours" 1 0 1 3 28 | head -1 | sed 's/.*| //'); LIGGGHTS: $(mpirun --version 2>&1 | head -1)"
for r in $(seq 1 "$rounds"); do
  echo "round $r"
  run "liggghts-1-r$r" liggghts 1 27
  run "dem-core-1-r$r" dem-core 1 27
  run "untracked-1-r$r" dem-core-untracked 1 27
  run "lean-1-r$r" dem-core-lean 1 27
  run "liggghts-2-r$r" liggghts 2 27
  run "dem-core-2-r$r" dem-core 2 27
  run "untracked-2-r$r" dem-core-untracked 2 27
  run "lean-2-r$r" dem-core-lean 2 27
done
run "liggghts-tiny" liggghts 1 3
run "dem-core-tiny" dem-core 1 3

python3 - "$out/runs.txt" "$steps" <<'PY' | tee "$out/summary.md"
import sys, statistics as st
rows = [l.split() for l in open(sys.argv[1])]
steps = int(sys.argv[2])
runs = {}
for name, code, cores, nx, sec, atoms, rss in rows:
    runs.setdefault((code, int(cores), int(nx)), []).append((float(sec), int(atoms), int(rss)))
def rates(key):
    return [a * steps / s / 1e6 for s, a, _ in runs[key]]
print("| case | LIGGGHTS 3.8, million particle-steps/s: mean (min-max) | dem-core | ratio of means "
      "| dem-core, dissipation not booked | ratio of means | dem-core lean (not booked, half-step dashpots) | ratio of means |")
print("|---|---|---|---|---|---|---|---|")
span = lambda x: f"{st.mean(x):.2f} ({min(x):.2f}-{max(x):.2f})"
for cores in (1, 2):
    l, d, u, n = (rates((code, cores, 27)) for code in ("liggghts", "dem-core", "dem-core-untracked", "dem-core-lean"))
    print(f"| five-plane bed, {cores} core(s), {len(l)} runs each | {span(l)} | {span(d)} | {st.mean(d) / st.mean(l):.2f} "
          f"| {span(u)} | {st.mean(u) / st.mean(l):.2f} | {span(n)} | {st.mean(n) / st.mean(l):.2f} |")
for code in ("liggghts", "dem-core", "dem-core-untracked", "dem-core-lean"):
    one, two = st.mean(rates((code, 1, 27))), st.mean(rates((code, 2, 27)))
    print(f"\n{code}: two cores give {two / one:.2f}x one core", end="")
print("\n")
for code in ("liggghts", "dem-core"):
    big = max(r for _, _, r in runs[(code, 1, 27)])
    (_, small_atoms, small) = runs[(code, 1, 3)][0]
    atoms = runs[(code, 1, 27)][0][1]
    print(f"{code}: peak RSS {big / 1024:.1f} MB at {atoms} particles, {small / 1024:.1f} MB at {small_atoms}: "
          f"{(big - small) * 1024 / (atoms - small_atoms):.0f} bytes per particle")
PY
