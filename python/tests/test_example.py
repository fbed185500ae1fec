"""examples/turntable.py runs and writes its figure."""
import os
import pathlib
import subprocess
import sys

import pytest

import fvr

SOURCE = pathlib.Path(os.environ.get("FVR_SOURCE_DIR", pathlib.Path(__file__).parents[2]))


def test_turntable_example(tmp_path):
    pytest.importorskip("matplotlib")
    out = tmp_path / "turntable.png"
    env = dict(os.environ, MPLBACKEND="Agg")
    proc = subprocess.run([sys.executable, str(SOURCE / "examples" / "turntable.py"),
                           "--size", "32", "--views", "4", "-o", str(out)],
                          capture_output=True, text=True, env=env, timeout=300)
    assert proc.returncode == 0, proc.stderr
    assert out.read_bytes()[:8] == b"\x89PNG\r\n\x1a\n"
    assert "phantom" in proc.stdout


@pytest.mark.skipif(not fvr.has_io, reason="built without file formats")
def test_turntable_example_bad_path(tmp_path):
    pytest.importorskip("matplotlib")
    proc = subprocess.run([sys.executable, str(SOURCE / "examples" / "turntable.py"),
                           str(tmp_path / "nothing.nrrd"), "-o", str(tmp_path / "t.png")],
                          capture_output=True, text=True, timeout=300)
    assert proc.returncode != 0
    assert "nothing.nrrd" in proc.stderr and "Traceback" not in proc.stderr
    assert not (tmp_path / "t.png").exists()
