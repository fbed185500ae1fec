"""NumPy results equal the command line's for the same inputs: the built `fvr` renders to
.nrrd, read back here with a reader that shares no code with fvr."""
import numpy as np
import pytest

import fvr
from conftest import read_nrrd, rel_l2, run_cli
from tolerances import CLI_PARITY

CASES = [
    # (CLI options, Renderer keyword arguments, views)
    (["--view", "30,20"], {}, [fvr.rotation_from_azimuth_elevation(30, 20)]),
    (["--view", "10,-40,15", "--filter", "kb:6", "--pad", "1.5"], {"filter": "kb:6", "pad": 1.5},
     [fvr.rotation_from_azimuth_elevation(10, -40, 15)]),
    (["--euler", "20,50,-30", "--size", "40x28", "--pixel", "0.8,1.3", "--centre", "14,17.5,15"],
     {"size": (40, 28), "pixel": (0.8, 1.3), "centre": (14, 17.5, 15)},
     [fvr.rotation_from_euler_zyz(20, 50, -30)]),
    (["--axis", "y", "--no-compensation", "--filter", "cubic"],
     {"compensate": False, "filter": "cubic"}, [fvr.rotation_for_axis("y")]),
    (["--turntable", "5", "--elevation", "15"], {}, list(fvr.turntable(5, 15))),
    (["--view", "60,30", "--method", "raycast"], {"method": "raycast"},
     [fvr.rotation_from_azimuth_elevation(60, 30)]),
]


@pytest.mark.parametrize("cli_args,kwargs,views", CASES)
def test_matches_cli(cli, tmp_path, cli_args, kwargs, views):
    out = tmp_path / "cli.nrrd"
    proc = run_cli(cli, "render", "phantom:shepp-logan:32", *cli_args, "--quiet", "-o", out)
    assert proc.returncode == 0, proc.stderr
    ref, fields = read_nrrd(out)
    vol = fvr.read_volume("phantom:shepp-logan:32")
    r = fvr.Renderer(vol.array, **kwargs)  # the array path (not the Volume) against the CLI
    mine = r.render(np.stack(views)) if len(views) > 1 else r.render(views[0])
    assert mine.shape == ref.shape, (mine.shape, fields["sizes"])
    assert rel_l2(mine, ref) <= CLI_PARITY


def test_cli_errors_match(cli, tmp_path):
    # The same one-line message as the command line for the same mistake, and the same
    # category: the exit code of ArgumentError (3) and of FileError (5).
    proc = run_cli(cli, "render", "phantom:gaussians:16", "--filter", "bogus", "-o",
                   tmp_path / "x.nrrd")
    assert proc.returncode == 3
    line = proc.stderr.strip().splitlines()[-1]
    assert line.startswith("fvr: error: ")
    with pytest.raises(fvr.ArgumentError) as e:
        fvr.Renderer(np.ones((4, 4, 4), np.float32), filter="bogus")
    assert str(e.value) in line
    missing = tmp_path / "missing.nrrd"
    proc = run_cli(cli, "render", missing, "-o", tmp_path / "y.nrrd")
    assert proc.returncode == 5
    with pytest.raises(fvr.FileError) as e:
        fvr.read_volume(str(missing))
    assert str(e.value) in proc.stderr
