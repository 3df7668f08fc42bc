#!/usr/bin/env bash
# Exact instruction counts of one thread's step on the periodic settled bed (the
# `bed_steps` example), by callgrind: the steady A/B instrument on a shared host, where
# whole runs of one build spread by 15 % and a VM may have no hardware counters.
# Counts are not time (a load that misses costs more than one that hits), so a change
# that the counts favour is still timed; but a bit-identical change that adds
# instructions shows here without noise. Valgrind reports AVX2 and no AVX-512, so the
# counts are those of the AVX2 path on any host, comparable across CPUs and sessions.
# Optional, never in CI; needs valgrind and python3.
#
#   bench/instruction_counts.sh [STEPS]    # default 10 (valgrind runs twice as many: the
#                                          # example's warm-up and its timed steps)
#
# CARGO_TARGET_DIR picks the build (to count a variant built elsewhere).
set -euo pipefail
root=$(cd "$(dirname "$0")/.." && pwd)
steps=${1:-10}
target=${CARGO_TARGET_DIR:-$root/target}
cd "$root"
cargo build --release -q -p dem-core --example bed_steps
bin="$target/release/examples/bed_steps"
out=$(mktemp -d)
trap 'rm -rf "$out"' EXIT
DEM_THREADS=1 valgrind --tool=callgrind --callgrind-out-file="$out/cg.out" \
    --toggle-collect='*step_inner*' "$bin" "$steps" > "$out/run.txt" 2> "$out/valgrind.txt"
particles=$(grep -o '^[0-9]* particles' "$out/run.txt" | grep -o '^[0-9]*')
callgrind_annotate --inclusive=yes --tree=caller --threshold=100 "$out/cg.out" > "$out/tree.txt" 2> /dev/null
python3 - "$out/tree.txt" "$particles" <<'EOF'
import re, sys
tree, particles = open(sys.argv[1]).read().splitlines(), int(sys.argv[2])
# name in the report -> the function's name as callgrind_annotate prints it
parts = {
    "step": "Simulation>::step_inner",
    "pair loop (with the kernel)": "PairContext::pairs_batched_avx2",
    "kernel": "batch::simd::evaluate_avx2",
    "second kick": "integrate::Kick::run",
    "drift": "integrate::Drift::drift",
}
count = lambda line: int(line.split()[0].replace(",", ""))
totals = {name: [0, 0] for name in parts}
callers = []  # the "<" lines (callers, with their numbers of calls) above a "*" line
for line in tree:
    if "  < " in line:
        callers.append(line)
        continue
    calls = sum(int(m.replace(",", "")) for c in callers for m in re.findall(r"\(([\d,]+)x\)", c))
    # A function's code inlined from other files has "*" lines of its own, which no
    # one calls: only the called one is its inclusive count.
    if "  *  " in line and calls:
        for name, fn in parts.items():
            if fn in line:
                totals[name][0] += count(line)
                totals[name][1] += calls
    callers = []
steps = totals["step"][1]
print(f"bed_steps on {particles} particles, one thread, valgrind's AVX2 path, {steps} steps counted")
for name, (inclusive, calls) in totals.items():
    per = inclusive / (steps * particles) if steps else float("nan")
    extra = f", {inclusive / calls:,.0f} per call ({calls:,} calls)" if name == "kernel" and calls else ""
    print(f"  {name:<28} {per:8.1f} instructions per particle-step{extra}")
EOF
