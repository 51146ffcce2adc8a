#!/usr/bin/env bash
# Installs evortho's build and test dependencies (Debian 12 packages).
# Idempotent: does nothing when every package is already installed.
set -euo pipefail
PACKAGES=(
  build-essential cmake pkg-config
  libceres-dev libsuitesparse-dev libopencv-dev libgdal-dev gdal-bin
  libhdf5-dev hdf5-tools libdeflate-dev liblzf-dev libflann-dev libeigen3-dev libgeographiclib-dev
  libcli11-dev nlohmann-json3-dev libyaml-cpp-dev libgtest-dev
  libtiff-dev libzstd-dev liblz4-dev
  python3-numpy python3-h5py python3-skimage
  clang libclang-rt-14-dev libomp-dev  # scripts/fuzz.sh: libFuzzer, ASan/UBSan, OpenMP for clang
  slurm-wlm munge  # tests/e2e/slurm_test.sh: a one-node Slurm (scripts/slurm_local.sh)
)
missing=()
for p in "${PACKAGES[@]}"; do
  dpkg-query -W -f='${Status}' "$p" 2>/dev/null | grep -q "install ok installed" || missing+=("$p")
done
if [ ${#missing[@]} -gt 0 ]; then
  echo "installing: ${missing[*]}"
  SUDO=""; [ "$(id -u)" -ne 0 ] && SUDO="sudo"
  $SUDO apt-get update -qq
  DEBIAN_FRONTEND=noninteractive $SUDO apt-get install -y -qq --no-install-recommends "${missing[@]}"
fi
