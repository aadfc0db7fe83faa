#!/usr/bin/env bash
# Fetch, on this machine, the wheels a lent NVIDIA GPU machine lacks for gpu_check.sh:
# OpenMM and its CUDA 13 platform, the version installed here, for that machine's
# Python 3.12 (its image has numpy, scipy, h5py, numba, tqdm, pytest, CMake and nvcc).
# They go to .whl/ (ignored by git, about 17 MB), which the device call carries.
set -euo pipefail
cd "$(dirname "$0")/.."
version=$(python -c "import openmm; print(openmm.__version__)")
tags=()
for n in 17 24 27 28 31 34 35 36 38 39; do tags+=(--platform "manylinux_2_${n}_x86_64"); done
mkdir -p .whl
python -m pip download -q --no-deps --only-binary=:all: --python-version 3.12 \
    --implementation cp "${tags[@]}" --platform manylinux2014_x86_64 -d .whl \
    "openmm==${version}" "openmm-cuda-13==${version}"
ls -l .whl
