"""Real volumes (the shared data folder; skipped when absent): every format read through the
module, and the module's renders of a real volume equal the command line's."""
import numpy as np
import pytest

import fvr
from conftest import read_nrrd, rel_l2, run_cli
from tolerances import CLI_PARITY

pytestmark = pytest.mark.skipif(not fvr.has_io, reason="built without file formats")

# (path in the data folder, shape (nz, ny, nx), spacing (x, y, z), (min, max, mean) of the
# voxels or None) from the folder's README.txt files, as tests/test_io.cpp checks them (the mean
# to its 4 decimals).
VOLUMES = [
    ("ct_head_vtk_quarter/quarter.nhdr", (93, 64, 64), (3.2, 3.2, 1.5), None),
    ("ct_tooth/tooth.nrrd", (161, 94, 103), (1, 1, 1), None),
    ("ct_bonsai/bonsai.vti", (256, 256, 256), (1, 1, 1), (0, 255, 13.7114)),
    ("ct_chest_lidc2/LIDC2.mha", (133, 256, 256), (1.406, 1.406, 2.5), (0, 255, 7.0545)),
    ("mr_brain_t1_stroke/T1.nii.gz", (140, 160, 124), (1, 1, 1), (0, 252, 44.4377)),
    ("mr_head_dicom_vsseg", (40, 512, 512), (0.41, 0.41, 1.5), None),
    ("microscopy_beads/Bead_Image1_crop.tif", (41, 150, 150), (0.0225, 0.0225, 0.125),
     (1, 156, 1.5651)),
    ("sim_hydrogen_orbital/hydrogen.vti", (64, 64, 64), (1, 1, 1), (0, 1, 0.0185)),
    ("sim_iron_protein/ironProt.vtk", (68, 68, 68), (1, 1, 1), (0, 255, 13.1383)),
]


@pytest.mark.parametrize("rel,shape,spacing,stats", VOLUMES)
def test_read_every_format(data, rel, shape, spacing, stats):
    vol = fvr.read_volume(str(data / rel))
    assert vol.shape == shape
    np.testing.assert_allclose(vol.spacing, spacing, rtol=2e-2)
    a = vol.array
    assert a.dtype == np.float32 and a.flags.c_contiguous and np.isfinite(a).all()
    assert a.max() > a.min()
    if stats is not None:  # the array holds the file's voxels, not only the right shape
        assert (a.min(), a.max()) == stats[:2]
        assert abs(a.mean(dtype=np.float64) - stats[2]) < 5.1e-5


def test_real_volume_matches_cli(cli, data, tmp_path):
    path = data / "ct_head_vtk_quarter" / "quarter.nhdr"
    out = tmp_path / "head.nrrd"
    proc = run_cli(cli, "render", path, "--view", "35,15", "--view", "-60,5", "--filter", "kb:6",
                   "--quiet", "-o", out)
    assert proc.returncode == 0, proc.stderr
    ref, _ = read_nrrd(out)
    vol = fvr.read_volume(str(path))
    r = fvr.Renderer(vol, filter="kb:6")
    views = np.stack([fvr.rotation_from_azimuth_elevation(35, 15),
                      fvr.rotation_from_azimuth_elevation(-60, 5)])
    mine = r.render(views)
    assert mine.shape == ref.shape
    assert rel_l2(mine, ref) <= CLI_PARITY
