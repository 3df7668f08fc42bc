#!/usr/bin/env bash
# Builds LIGGGHTS-PUBLIC 3.8, the peer of BENCHMARKS.md, from its public source, for the
# side-by-side runs of `bench/liggghts/side_by_side.sh`. Optional and outside the
# workspace's build: nothing in CI or in the tests calls it.
#
#   bench/liggghts/build.sh [SOURCE]
#
# SOURCE: a LIGGGHTS-PUBLIC checkout; without it the script clones
# https://github.com/CFDEMproject/LIGGGHTS-PUBLIC (depth 1) into $LIGGGHTS_DIR.
# LIGGGHTS_DIR: where the build goes (default target/liggghts); JOBS: make's jobs.
# Result: $LIGGGHTS_DIR/lmp_bench, an OpenMPI build with -O2 (LIGGGHTS's own
# Makefile.mpi flags: -O2 -funroll-loops -fstrict-aliasing), no VTK, and the contact
# models of the decks compiled as specialised templates.
set -euo pipefail
root=$(cd "$(dirname "$0")/../.." && pwd)
dir=${LIGGGHTS_DIR:-$root/target/liggghts}
mkdir -p "$dir"
dir=$(cd "$dir" && pwd)
src=${1:-}
if [ -z "$src" ]; then
  src=$dir/LIGGGHTS-PUBLIC
  [ -d "$src/src" ] || git clone --depth 1 https://github.com/CFDEMproject/LIGGGHTS-PUBLIC.git "$src"
fi
[ -f "$src/src/Make.sh" ] || { echo "error: $src is not a LIGGGHTS-PUBLIC checkout (no src/Make.sh)" >&2; exit 1; }
if ! { command -v mpic++ && echo '#include <mpi.h>' | mpic++ -x c++ -fsyntax-only -; } >/dev/null 2>&1; then
  echo "installing OpenMPI (Debian's libopenmpi-dev and openmpi-bin)"
  (export DEBIAN_FRONTEND=noninteractive; apt-get update -qq && apt-get install -y -qq libopenmpi-dev openmpi-bin >/dev/null)
fi
build=$dir/src
rm -rf "$build"
cp -r "$src/src" "$build"
cd "$build"
# LIGGGHTS compiles a contact model combination as a specialised template only when it
# is whitelisted, and otherwise runs a generic path it says is up to 20 % slower. The
# list holds the decks' combinations (the bed and the pile: Hertz, Mindlin history,
# EPSD2 rolling, without and with SJKR cohesion); listing only these keeps the build
# short.
cat > style_contact_model.whitelist <<'LIST'
GRAN_MODEL(HERTZ, TANGENTIAL_HISTORY, COHESION_OFF, ROLLING_EPSD2, SURFACE_DEFAULT)
GRAN_MODEL(HERTZ, TANGENTIAL_HISTORY, COHESION_SJKR, ROLLING_EPSD2, SURFACE_DEFAULT)
LIST
sed -e 's/-DLAMMPS_VTK//' -e 's/^VTK_INC.*/VTK_INC =/' -e 's/^VTK_PATH.*/VTK_PATH =/' \
  -e 's/^VTK_LIB.*/VTK_LIB =/' -e '1s/.*/# bench = mpic++, -O2, no VTK (bench\/liggghts\/build.sh)/' \
  MAKE/Makefile.mpi > MAKE/Makefile.bench
make -j"${JOBS:-$(nproc)}" bench > "$dir/build.log" 2>&1 || { tail -30 "$dir/build.log" >&2; exit 1; }
cp lmp_bench "$dir/lmp_bench"
echo "built $dir/lmp_bench ($(g++ --version | head -1), $(mpirun --version 2>&1 | head -1))"
