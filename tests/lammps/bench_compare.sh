#!/usr/bin/env bash
# kappa's and LAMMPS's particle-steps/s on the same packing, median of several runs, and their
# ratio. Arguments are passed on to the example (defaults: --n 10000 --phi 0.88 --steps 2000
# --repeats 5 --threads 1 --procs 1), e.g.:
#   tests/lammps/bench_compare.sh --n 10000 --phi 0.88 --steps 2000 --repeats 5 --json
# Needs `lmp` (Debian's lammps; tests/setup.sh installs it) and, for --procs > 1, mpirun.
set -euo pipefail
cd "$(dirname "$0")/../.."
command -v lmp >/dev/null 2>&1 || [ -n "${KAPPA_LMP:-}" ] || {
  echo "bench_compare: lmp not found; run tests/setup.sh or apt-get install lammps" >&2
  exit 2
}
exec cargo run --quiet --release -p kappa-lammps --example bench_compare -- "$@"
