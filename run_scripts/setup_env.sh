#!/usr/bin/env bash
# Creates (or reuses) the virtual environment .venv with MPI, parallel HDF5 and parsph installed.
# Idempotent: a second call with a complete .venv only checks it and returns.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/.venv"
stamp="$venv/.parsph-env-complete"

if [ -f "$stamp" ] && "$venv/bin/python" -c "import parsph, numba, mpi4py, h5py" 2>/dev/null; then
    exit 0
fi

echo "[setup] building the environment in $venv (MPI, parallel HDF5, parsph)"
if ! command -v mpicc >/dev/null 2>&1 || ! pkg-config --exists hdf5-mpich 2>/dev/null; then
    if [ "$(id -u)" = 0 ] && command -v apt-get >/dev/null 2>&1; then
        export DEBIAN_FRONTEND=noninteractive
        apt-get update -qq
        apt-get install -y -qq mpich libmpich-dev libhdf5-mpich-dev pkg-config >/dev/null
    else
        echo "[setup] need mpich and libhdf5-mpich-dev (Debian names); install them or run as root" >&2
        exit 1
    fi
fi

python3 -m venv "$venv"
pip="$venv/bin/python -m pip"
$pip install -q --upgrade pip "setuptools>=77" wheel
$pip install -q numpy Cython pkgconfig
if ! "$venv/bin/python" -c "import mpi4py" 2>/dev/null; then
    MPICC=mpicc $pip install -q --no-binary=mpi4py mpi4py
fi
if ! "$venv/bin/python" -c "import h5py, sys; sys.exit(0 if h5py.get_config().mpi else 1)" 2>/dev/null; then
    CC=mpicc HDF5_MPI=ON HDF5_PKGCONFIG_NAME=hdf5-mpich \
        $pip install -q --no-binary=h5py --no-build-isolation h5py
fi
$pip install -q -e "$root[test]"
touch "$stamp"
echo "[setup] environment ready"
