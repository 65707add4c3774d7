#!/usr/bin/env bash
# Installs the Debian 12 packages lpbf needs, only those that are missing (idempotent). Run as root.
# Usage: bash scripts/install-deps.sh [--bench] [--fuzz]
#   --bench adds LIGGGHTS for the side-by-side benchmarks; --fuzz adds clang with libFuzzer and the sanitizer
#   runtimes for bench/fuzz.sh (clang 14's libFuzzer is part of libclang-rt-14-dev; libfuzzer-14-dev, a standalone
#   libFuzzer.a, is not needed).
#
# Packages go in with --no-install-recommends: LIGGGHTS recommends ParaView, whose python3-paraview conflicts with
# python3-vtk9, and apt resolves that by removing python3-vtk9 and with it libvtk9-dev, after which the project no
# longer configures. Before installing, apt's simulation (apt-get -s) is read and the script refuses, naming the
# packages, if apt would remove anything.
set -euo pipefail

packages=(
  build-essential cmake make git pkg-config ccache
  libeigen3-dev libcgal-dev libhdf5-dev zlib1g-dev libcli11-dev libvtk9-dev libgtest-dev libbenchmark-dev
  nlohmann-json3-dev libtomlplusplus-dev libpolyclipping-dev
  gnuplot-nox hdf5-tools python3 python3-h5py python3-numpy libsuitesparse-dev calculix-ccx
  libopenblas0-serial
)
# libopenblas0-serial: an optimised BLAS behind libblas.so.3 for CHOLMOD's supernodal factorisation in lpbf-stress
# (Debian's reference BLAS makes the factorisation and its triangular solves 2-3x slower; docs/validation/stress.md).
for option in "$@"; do
  case "$option" in
    --bench) packages+=(liggghts hyperfine) ;;
    --fuzz) packages+=(clang libclang-rt-14-dev) ;;
    *) echo "install-deps: unknown option '$option' (--bench, --fuzz)" >&2; exit 2 ;;
  esac
done

installed() { dpkg-query -W -f='${Status}' "$1" 2>/dev/null | grep -q "install ok installed"; }

missing=()
for p in "${packages[@]}"; do
  if ! installed "$p"; then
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

export DEBIAN_FRONTEND=noninteractive
apt_options=(-y -qq --no-install-recommends)
apt-get update -qq

# What would apt do? "Remv <package> [...]" lines in the simulation are packages it would remove to resolve a conflict.
if ! simulation=$(apt-get -s "${apt_options[@]}" install "${missing[@]}" 2>&1); then
  printf '%s\n' "$simulation" >&2
  echo "install-deps: apt cannot install ${missing[*]} (its simulation failed, above); nothing was changed" >&2
  exit 1
fi
mapfile -t removals < <(awk '$1 == "Remv" { print $2 }' <<<"$simulation")
if ((${#removals[@]} > 0)); then
  needed=()
  for r in "${removals[@]}"; do
    for p in "${packages[@]}"; do
      [[ "$r" == "$p" ]] && needed+=("$r")
    done
  done
  echo "install-deps: refusing: installing ${missing[*]} would make apt remove: ${removals[*]}" >&2
  if ((${#needed[@]} > 0)); then
    echo "install-deps: lpbf needs ${needed[*]}: the project would no longer configure or build" >&2
  fi
  if printf '%s\n' "${removals[@]}" | grep -qx -e python3-paraview -e python3-vtk9; then
    echo "install-deps: Debian 12's python3-paraview conflicts with python3-vtk9, which libvtk9-dev needs;" >&2
    echo "install-deps: ParaView and lpbf's build cannot share this system through apt; for ParaView beside the" >&2
    echo "install-deps: build's VTK, unpacked into a private prefix: bash scripts/paraview-beside-vtk.sh" >&2
  fi
  echo "install-deps: nothing was changed" >&2
  exit 1
fi

echo "install-deps: installing ${missing[*]}"
apt-get install "${apt_options[@]}" "${missing[@]}"
echo "install-deps: done"
