#!/usr/bin/env bash
# The pile benchmark, LIGGGHTS 3.8 (bench/liggghts/pile.in) against `straw pile` on
# straw-model/scenes/pile-liggghts.toml, the same set-up, on one core each, ROUNDS
# interleaved rounds (LIGGGHTS, then dem-core), each a whole run in its own process
# with its wall and CPU time and peak memory by /usr/bin/time -v. Optional, never in CI.
#
#   bench/liggghts/build.sh                   # once: builds target/liggghts/lmp_bench
#   bench/liggghts/pile_side_by_side.sh [ROUNDS]   # default 2 rounds
#
# LMP: the LIGGGHTS binary (default target/liggghts/lmp_bench); OUT: logs and summary
# (default target/pile-side-by-side).
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
rounds=${1:-2}
lmp=${LMP:-$root/target/liggghts/lmp_bench}
out=${OUT:-$root/target/pile-side-by-side}
[ -x "$lmp" ] || { echo "error: no LIGGGHTS binary at $lmp: run bench/liggghts/build.sh first, or set LMP" >&2; exit 1; }
mkdir -p "$out"
out=$(cd "$out" && pwd)
(cd "$root" && cargo build --release --quiet -p straw-model --bin straw)
straw=$root/target/release/straw
as_root=()
[ "$(id -u)" = 0 ] && as_root=(--allow-run-as-root)

# The tube as a triangle mesh: radius 20 mm, z from 0 to 80 mm, 64 facets around and 16
# rows up (rows of 5 mm, so a particle near the wall meets few triangles).
python3 - "$out/tube.stl" <<'PY'
import math, sys
r, h, n, m = 0.02, 0.08, 64, 16
with open(sys.argv[1], "w") as f:
    f.write("solid tube\n")
    for i in range(n):
        a0, a1 = 2 * math.pi * i / n, 2 * math.pi * (i + 1) / n
        am = 0.5 * (a0 + a1)
        for j in range(m):
            z0, z1 = h * j / m, h * (j + 1) / m
            p = [(r * math.cos(a0), r * math.sin(a0), z0), (r * math.cos(a1), r * math.sin(a1), z0),
                 (r * math.cos(a1), r * math.sin(a1), z1), (r * math.cos(a0), r * math.sin(a0), z1)]
            for tri in ((p[0], p[1], p[2]), (p[0], p[2], p[3])):
                f.write(f"facet normal {-math.cos(am)} {-math.sin(am)} 0\n outer loop\n")
                for v in tri:
                    f.write(f"  vertex {v[0]:.9e} {v[1]:.9e} {v[2]:.9e}\n")
                f.write(" endloop\nendfacet\n")
    f.write("endsolid tube\n")
PY

: > "$out/runs.txt"
cd "$out"
for r in $(seq 1 "$rounds"); do
  echo "round $r"
  /usr/bin/time -v -o "liggghts-$r.time" mpirun "${as_root[@]}" --bind-to core -np 1 "$lmp" \
    -in "$root/bench/liggghts/pile.in" -log "liggghts-$r.log" > /dev/null
  /usr/bin/time -v -o "dem-core-$r.time" "$straw" pile --scene "$root/straw-model/scenes/pile-liggghts.toml" \
    --threads 1 --force --out "$out/dem-core-$r" > "dem-core-$r.log" 2>&1
  for code in liggghts dem-core; do
    wall=$(awk '/Elapsed \(wall clock\)/ {n = split($NF, t, ":"); s = 0; for (i = 1; i <= n; i++) s = s * 60 + t[i]; print s}' "$code-$r.time")
    cpu=$(awk -F: '/User time|System time/ {s += $2} END {print s}' "$code-$r.time")
    rss=$(awk -F: '/Maximum resident set size/ {gsub(/ /, "", $2); print $2}' "$code-$r.time")
    echo "$code $r $wall $cpu $rss" | tee -a runs.txt
  done
done
# Particles at the end: LIGGGHTS's last thermo line; dem-core's pile.csv.
left_l=$(awk '/^Loop time/ {n = $12} END {print n}' "liggghts-$rounds.log")
left_d=$(($(wc -l < "dem-core-$rounds/pile.csv") - 1))
python3 - runs.txt "$left_l" "$left_d" <<'PY' | tee summary.md
import sys, statistics as st
rows = [l.split() for l in open(sys.argv[1])]
by = {}
for code, r, wall, cpu, rss in rows:
    by.setdefault(code, []).append((float(wall), float(cpu), int(rss)))
print("| code | wall s: mean (min-max) | CPU s: mean | peak RSS MB | particles at the end |")
print("|---|---|---|---|---|")
left = {"liggghts": sys.argv[2], "dem-core": sys.argv[3]}
for code in ("liggghts", "dem-core"):
    w = [x[0] for x in by[code]]
    print(f"| {code} | {st.mean(w):.1f} ({min(w):.1f}-{max(w):.1f}) | {st.mean(x[1] for x in by[code]):.1f} "
          f"| {max(x[2] for x in by[code]) / 1024:.1f} | {left[code]} |")
l, d = st.mean(x[0] for x in by["liggghts"]), st.mean(x[0] for x in by["dem-core"])
print(f"\ndem-core takes {d / l:.2f} of LIGGGHTS's wall time ({l / d:.2f}x its speed) on the same set-up")
PY
