#!/usr/bin/env bash
# Installs the Debian 12 packages lpbf needs, only those that are missing (idempotent). Run as root.
# Usage: bash scripts/install-deps.sh [--bench]   (--bench adds LIGGGHTS for the side-by-side benchmarks)
set -euo pipefail

packages=(
  build-essential cmake make git pkg-config ccache
  libeigen3-dev libcgal-dev libhdf5-dev libcli11-dev libvtk9-dev libgtest-dev libbenchmark-dev
  nlohmann-json3-dev libtomlplusplus-dev libpolyclipping-dev
  gnuplot-nox hdf5-tools python3 python3-h5py python3-numpy libsuitesparse-dev calculix-ccx
  libopenblas0-serial
)
# libopenblas0-serial: an optimised BLAS behind libblas.so.3 for CHOLMOD's supernodal factorisation in lpbf-stress
# (Debian's reference BLAS makes the factorisation and its triangular solves 2-3x slower; docs/validation/stress.md).
if [[ "${1:-}" == "--bench" ]]; then
  packages+=(liggghts hyperfine)
fi

missing=()
for p in "${packages[@]}"; do
  if ! dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed"; then
    missing+=("$p")
  fi
done

if ((${#missing[@]} == 0)); then
  echo "install-deps: all ${#packages[@]} packages already installed"
  exit 0
fi

if [[ $(id -u) -ne 0 ]]; then
  echo "install-deps: missing packages: ${missing[*]}" >&2
  echo "install-deps: run as root (or: sudo bash scripts/install-deps.sh)" >&2
  exit 1
fi

# Debian 12's ParaView package conflicts with python3-vtk9, which libvtk9-dev needs.
if dpkg-query -W -f='${Status}' python3-paraview 2>/dev/null | grep -q "install ok installed" &&
   printf '%s\n' "${missing[@]}" | grep -qx libvtk9-dev; then
  echo "install-deps: python3-paraview is installed and conflicts with libvtk9-dev (python3-vtk9)." >&2
  echo "install-deps: remove it first: apt-get remove python3-paraview paraview" >&2
  exit 1
fi

echo "install-deps: installing ${missing[*]}"
export DEBIAN_FRONTEND=noninteractive
apt-get update -qq
apt-get install -y -qq "${missing[@]}"
echo "install-deps: done"
