#!/usr/bin/env bash
# Creates (or reuses) the virtual environment .venv with MPI, parallel HDF5 and parsph installed.
# Idempotent: a second call with a complete .venv only checks it and returns.
set -euo pipefail
root="$(cd "$(dirname "${BASH_SOURCE[0]}")/.." && pwd)"
venv="$root/.venv"
stamp="$venv/.parsph-env-complete"

if [ -f "$stamp" ] && [ -x "$venv/bin/mpiexec" ] && "$venv/bin/python" -c "import parsph, numba, mpi4py, h5py" 2>/dev/null; then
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

# MPICH's own compiler and launcher by name: another MPI (ParaView's packages bring Open MPI) may own the
# generic mpicc / mpiexec alternatives, and mixing two MPIs in one environment fails at run time
mpicc_mpich="$(command -v mpicc.mpich || command -v mpicc)"
mpiexec_mpich="$(command -v mpiexec.mpich || command -v mpiexec)"
python3 -m venv "$venv"
rm -f "$venv/bin/mpiexec"  # a wrapper, not a link: hydra finds its proxy beside the path it was started by
printf '#!/bin/sh\nexec %s "$@"\n' "$mpiexec_mpich" > "$venv/bin/mpiexec"
chmod +x "$venv/bin/mpiexec"
pip="$venv/bin/python -m pip"
$pip install -q --upgrade pip "setuptools>=77" wheel
$pip install -q numpy Cython pkgconfig
if ! "$venv/bin/python" -c "import mpi4py" 2>/dev/null; then
    MPICC="$mpicc_mpich" $pip install -q --no-binary=mpi4py mpi4py
fi
if ! "$venv/bin/python" -c "import h5py, sys; sys.exit(0 if h5py.get_config().mpi else 1)" 2>/dev/null; then
    CC="$mpicc_mpich" HDF5_MPI=ON HDF5_PKGCONFIG_NAME=hdf5-mpich \
        $pip install -q --no-binary=h5py --no-build-isolation h5py
fi
$pip install -q -e "$root[test]"
touch "$stamp"
echo "[setup] environment ready"
