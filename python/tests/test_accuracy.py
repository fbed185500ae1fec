"""Analytic accuracy through the Python API: the phantoms' exact line integrals, and a
Gaussian volume built and projected here in NumPy (closed form), which shares no code with fvr
and pins down the axis order, spacing, rotation centre and image orientation of the binding."""
import math

import numpy as np
import pytest

import fvr
from conftest import rel_l2
from tolerances import (GEOMETRY_KAISER_BESSEL, KAISER_BESSEL_PAD2, RAYCAST_ANALYTIC,
                        SHEPP_LOGAN_HARD_EDGES, TRILINEAR_PAD2, BATCH_VS_SINGLE)

# Five oblique views (azimuth, elevation, roll), none on an axis.
OBLIQUE = [(30, 20, 0), (75, -35, 10), (142, 12, -25), (205, 48, 5), (318, -15, 60)]


def oblique_views():
    return np.stack([fvr.rotation_from_azimuth_elevation(*v) for v in OBLIQUE])


@pytest.mark.parametrize("filt,tol", [("trilinear", TRILINEAR_PAD2), ("kb:6", KAISER_BESSEL_PAD2),
                                      ("kb:8", KAISER_BESSEL_PAD2)])
def test_gaussian_phantom_against_analytic(filt, tol):
    # 64^3, unit spacing: the setting of the README's accuracy table the bounds come from.
    ph = fvr.make_phantom("gaussians", 64)
    vol = fvr.sample_phantom(ph, 64)
    r = fvr.Renderer(vol, filter=filt, pad=2)
    views = oblique_views()
    images = r.render(views)
    exact = fvr.analytic_projection(ph, views, r.detector)
    assert images.shape == exact.shape == (5,) + r.shape
    for i in range(len(views)):
        assert rel_l2(images[i], exact[i]) < tol, (filt, OBLIQUE[i])


def test_raycast_against_analytic():
    ph = fvr.make_phantom("gaussians", 40)
    r = fvr.Renderer(fvr.sample_phantom(ph, 40), method="raycast")
    views = oblique_views()[:3]
    exact = fvr.analytic_projection(ph, views, r.detector)
    for i, img in enumerate(r.render(views)):
        assert rel_l2(img, exact[i]) < RAYCAST_ANALYTIC


def test_batch_equals_single_views():
    ph = fvr.make_phantom("gaussians", 32)
    r = fvr.Renderer(fvr.sample_phantom(ph, 32), threads=2)
    views = oblique_views()
    batch = r.render(views)
    for i in range(len(views)):
        assert rel_l2(batch[i], r.render(views[i])) < BATCH_VS_SINGLE


# ---- a volume and its projections computed here -------------------------------------------------

SHAPE = (48, 36, 40)                  # (nz, ny, nx): every axis a different length
SPACING = np.array([1.0, 1.2, 0.8])   # (sx, sy, sz)
CENTRE = np.array([18.5, 20.0, 25.25])  # rotation centre, continuous voxel index (i, j, k)
# Two Gaussians (physical centre relative to voxel (0, 0, 0), sigmas >= 2.5 voxels on every
# axis, amplitude), well inside the box so that no view clips them.
BLOBS = [((22.0, 19.0, 21.0), (2.8, 3.2, 2.6), 1.0),
         ((16.0, 24.0, 17.0), (3.0, 3.6, 2.4), 0.6)]


def numpy_volume():
    nz, ny, nx = SHAPE
    x = np.arange(nx) * SPACING[0]
    y = np.arange(ny) * SPACING[1]
    z = np.arange(nz) * SPACING[2]
    zz, yy, xx = np.meshgrid(z, y, x, indexing="ij")   # NumPy order (z, y, x)
    v = np.zeros(SHAPE)
    for c, s, a in BLOBS:
        v += a * np.exp(-0.5 * (((xx - c[0]) / s[0]) ** 2 + ((yy - c[1]) / s[1]) ** 2
                                + ((zz - c[2]) / s[2]) ** 2))
    return v


def numpy_projection(rot, width, height, du, dv):
    """Closed-form line integrals of BLOBS along the rays of geometry.hpp."""
    rot = np.asarray(rot, dtype=np.float64)
    u, w, d = rot[:, 0], rot[:, 1], rot[:, 2]
    c = CENTRE * SPACING
    a = (np.arange(width) - width // 2) * du
    b = (np.arange(height) - height // 2) * dv
    bb, aa = np.meshgrid(b, a, indexing="ij")          # image (H, W): row b, column a
    p = c + aa[..., None] * u + bb[..., None] * w
    out = np.zeros((height, width))
    for g, s, amp in BLOBS:
        inv = 1.0 / np.asarray(s) ** 2
        q = p - np.asarray(g)
        dd = np.sum(d * d * inv)
        qd = np.sum(q * d * inv, axis=-1)
        qq = np.sum(q * q * inv, axis=-1)
        out += amp * math.sqrt(2 * math.pi / dd) * np.exp(-0.5 * (qq - qd * qd / dd))
    return out


@pytest.mark.parametrize("dtype", [np.float32, np.float64])
def test_numpy_gaussians_geometry(dtype):
    vol = numpy_volume().astype(dtype)
    r = fvr.Renderer(vol, spacing=tuple(SPACING), filter="kb:8", centre=tuple(CENTRE),
                     size=(60, 52), pixel=(0.9, 0.7))
    det = r.detector
    assert (det.width, det.height, det.du, det.dv) == (60, 52, 0.9, 0.7)
    views = np.concatenate([oblique_views()[:3],
                            np.stack([fvr.rotation_for_axis(a) for a in ("x", "y", "-z")])])
    images = r.render(views)
    assert images.shape == (6, 52, 60) and images.dtype == np.float32
    for rot, img in zip(views, images):
        ref = numpy_projection(rot, 60, 52, 0.9, 0.7)
        assert rel_l2(img, ref) < GEOMETRY_KAISER_BESSEL


def test_numpy_gaussians_raycast():
    vol = numpy_volume().astype(np.float32)
    r = fvr.Renderer(vol, spacing=tuple(SPACING), method="raycast", centre=tuple(CENTRE))
    rot = fvr.rotation_from_euler_zyz(20, 50, -30)
    ref = numpy_projection(rot, r.detector.width, r.detector.height, r.detector.du, r.detector.dv)
    assert rel_l2(r.render(rot), ref) < RAYCAST_ANALYTIC


def test_shepp_logan_projection_is_consistent():
    # Ellipsoids are not band-limited: a coarse check that the image is the phantom's. Its mass
    # is right to 1% (the integral of every projection is the volume's total), which a mirrored
    # or transposed image would keep; so also the picture, to the bound of point-sampled edges.
    ph = fvr.make_phantom("shepp-logan", 64)
    vol = fvr.sample_phantom(ph, 64)
    r = fvr.Renderer(vol, filter="kb:6")
    rot = fvr.rotation_from_azimuth_elevation(40, 25)
    img = r.render(rot)
    exact = fvr.analytic_projection(ph, rot, r.detector)
    total = vol.array.sum(dtype=np.float64)  # voxel volume 1
    assert abs(img.sum(dtype=np.float64) - total) < 1e-2 * total
    assert abs(exact.sum(dtype=np.float64) - total) < 2e-2 * total
    assert rel_l2(img, exact) < SHEPP_LOGAN_HARD_EDGES
    assert rel_l2(img[:, ::-1], exact) > 2 * SHEPP_LOGAN_HARD_EDGES  # the bound tells them apart
