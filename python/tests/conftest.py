"""Shared helpers of the Python tests: paths from CTest's environment, an NRRD reader that
shares no code with fvr, and the relative L2 error."""
import gzip
import os
import pathlib
import subprocess

import numpy as np
import pytest

import fvr


def rel_l2(a, b):
    """||a - b|| / ||b|| in float64."""
    a = np.asarray(a, dtype=np.float64)
    b = np.asarray(b, dtype=np.float64)
    return float(np.linalg.norm(a - b) / np.linalg.norm(b))


def read_nrrd(path):
    """An attached NRRD file (raw or gzip, float32) read with the standard library only: the
    tests' reference for what the command line wrote, independent of fvr's readers."""
    data = pathlib.Path(path).read_bytes()
    end = data.index(b"\n\n")
    lines = data[:end].decode("ascii").splitlines()
    assert lines[0].startswith("NRRD"), lines[0]
    fields = {}
    for line in lines[1:]:
        if line.startswith("#") or ":" not in line:
            continue
        key, value = line.split(":", 1)
        fields[key.strip().lower()] = value.strip().lstrip("=").strip()
    assert fields["type"] in ("float", "float32"), fields["type"]
    sizes = [int(s) for s in fields["sizes"].split()]
    body = data[end + 2:]
    if fields.get("encoding", "raw") in ("gzip", "gz"):
        body = gzip.decompress(body)
    else:
        assert fields.get("encoding", "raw") == "raw", fields["encoding"]
    order = ">" if fields.get("endian", "little") == "big" else "<"
    array = np.frombuffer(body, dtype=order + "f4", count=int(np.prod(sizes)))
    # NRRD lists sizes fastest axis first: (W, H[, B]) -> NumPy (B, H, W).
    return array.reshape(sizes[::-1]).astype(np.float32), fields


@pytest.fixture(scope="session")
def cli():
    """The fvr command built with this module (FVR_CLI, set by CTest)."""
    path = os.environ.get("FVR_CLI")
    if not path or not os.access(path, os.X_OK):
        pytest.skip("FVR_CLI is not set to the built fvr command (run through ctest)")
    return path


def run_cli(cli_path, *args):
    proc = subprocess.run([cli_path, *map(str, args)], capture_output=True, text=True,
                          timeout=300)
    return proc


def data_dir():
    """The real volumes: FVR_DATA_DIR, else FVR_TEST_DATA_DIR (set by CTest beside the
    repository); None when absent."""
    for var in ("FVR_DATA_DIR", "FVR_TEST_DATA_DIR"):
        d = os.environ.get(var)
        if d and os.path.isdir(d):
            return pathlib.Path(d)
    return None


@pytest.fixture(scope="session")
def data():
    d = data_dir()
    if d is None:
        pytest.skip("no real volumes (set FVR_DATA_DIR to the shared data folder)")
    return d


@pytest.fixture(scope="session")
def gaussians32():
    """A 32^3 Gaussian phantom, unit spacing: (Phantom, Volume)."""
    ph = fvr.make_phantom("gaussians", 32)
    return ph, fvr.sample_phantom(ph, 32)
