#!/usr/bin/env bash
# Installs the system packages kappa's tests and reports use, when they are missing.
# Debian/Ubuntu: uses apt-get (as root, or through sudo). Elsewhere, or without the right
# to install, it says what is missing and carries on: tests that need a missing tool skip
# (unless KAPPA_REQUIRE_TOOLS=1, as in CI, where they fail).
set -euo pipefail

need_deb=()
command -v lmp >/dev/null 2>&1 || need_deb+=(lammps)
dpkg -s libhdf5-dev >/dev/null 2>&1 || need_deb+=(libhdf5-dev)
command -v pkg-config >/dev/null 2>&1 || need_deb+=(pkg-config)
# The report's figures need a font; its test renders the page in headless Chromium.
dpkg -s fonts-dejavu-core >/dev/null 2>&1 || need_deb+=(fonts-dejavu-core)
command -v chromium >/dev/null 2>&1 || need_deb+=(chromium)
# The Slurm tests start a single-node cluster on localhost.
dpkg -s slurm-wlm >/dev/null 2>&1 || need_deb+=(slurm-wlm)
dpkg -s munge >/dev/null 2>&1 || need_deb+=(munge)

if [ ${#need_deb[@]} -gt 0 ]; then
  if ! command -v apt-get >/dev/null 2>&1; then
    echo "kappa setup: not a Debian system; please install: ${need_deb[*]} (LAMMPS with the GRANULAR package, HDF5 1.10.7+ headers, a TrueType font, Chromium)" >&2
  else
    SUDO=""
    if [ "$(id -u)" != 0 ]; then
      if command -v sudo >/dev/null 2>&1 && sudo -n true 2>/dev/null; then SUDO="sudo -n"; else SUDO="none"; fi
    fi
    if [ "$SUDO" = none ]; then
      echo "kappa setup: cannot install as $(id -un); ask an administrator for: apt-get install -y ${need_deb[*]}" >&2
    else
      echo "kappa setup: installing ${need_deb[*]}" >&2
      $SUDO apt-get update -qq
      DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq "${need_deb[@]}" >/dev/null
    fi
  fi
fi

# Python packages the tests read results with (h5py, mcap), and those of the `kappa` Python
# package (crates/python): maturin builds it, pandas and xarray (with h5netcdf) hold what it reads, matplotlib
# draws its example, pytest runs its tests. From PyPI.
py_need=()
for mod in numpy mcap h5py h5netcdf maturin pandas xarray matplotlib pytest; do python3 -c "import $mod" >/dev/null 2>&1 || py_need+=("$mod"); done
if [ ${#py_need[@]} -gt 0 ]; then
  python3 -m pip install -q "${py_need[@]}" || echo "kappa setup: could not pip install ${py_need[*]}; the tests that read results from Python will fail" >&2
fi
