#!/usr/bin/env python3
"""A turntable of X-ray projections with fvr, saved as one matplotlib figure.

Renders N views evenly spaced in azimuth of the 3D Shepp-Logan phantom, and of a real volume
when a path is given (any format fvr reads: .nrrd, .nhdr, .mha, .nii.gz, a DICOM folder, .tif,
.vtk, .vti), one row per volume, with the phantom's error against its exact line integrals.

    python3 examples/turntable.py                       # the phantom only
    python3 examples/turntable.py head.nrrd --views 8 --elevation 20 -o turntable.png

Needs the fvr package on the path (PYTHONPATH=build/python after a CMake build) and matplotlib.
"""
import argparse
import sys

import numpy as np

import fvr


def turntable_row(renderer, views):
    images = renderer.render(views)  # (N, H, W) float32 line integrals
    return images


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("volume", nargs="?", help="a volume file or folder (default: phantom only)")
    p.add_argument("--views", type=int, default=6, help="views around the turntable")
    p.add_argument("--elevation", type=float, default=15.0, help="elevation, degrees")
    p.add_argument("--size", type=int, default=128, help="phantom voxels per side")
    p.add_argument("--filter", default="kb:6", help="slice filter (default kb:6)")
    p.add_argument("--backend", default="cpu", choices=["cpu", "cuda"])
    p.add_argument("-o", "--output", default="turntable.png", help="figure file")
    a = p.parse_args()

    try:
        views = fvr.turntable(a.views, a.elevation)
        rows = []
        phantom = fvr.make_phantom("shepp-logan", a.size)
        vol = fvr.sample_phantom(phantom, a.size)
        r = fvr.Renderer(vol, filter=a.filter, backend=a.backend)
        images = turntable_row(r, views)
        exact = fvr.analytic_projection(phantom, views, r.detector)
        err = np.linalg.norm(images - exact) / np.linalg.norm(exact)
        print(f"phantom shepp-logan {a.size}^3: {r.description}; relative L2 error against "
              f"the exact line integrals {err:.2e} (ellipsoid edges are not band-limited)")
        rows.append((f"Shepp-Logan {a.size}³", images))
        if a.volume:
            vol = fvr.read_volume(a.volume)
            r = fvr.Renderer(vol, filter=a.filter, backend=a.backend)
            rows.append((a.volume, turntable_row(r, views)))
            print(f"{a.volume}: {vol.shape} voxels (z, y, x), spacing {vol.spacing}; "
                  f"{r.description}, {r.times['total_ms']:.1f} ms for {a.views} views")
    except fvr.Error as e:
        print(f"turntable.py: error: {e}", file=sys.stderr)
        return 1

    import matplotlib  # noqa: PLC0415 (after the work, so errors come first)

    matplotlib.use("Agg")
    import matplotlib.pyplot as plt  # noqa: PLC0415

    fig, axes = plt.subplots(len(rows), a.views, figsize=(2.2 * a.views, 2.4 * len(rows)),
                             squeeze=False)
    for row, (name, images) in zip(axes, rows):
        lo, hi = np.percentile(images, [0.5, 99.5])
        for i, (ax, img) in enumerate(zip(row, images)):
            ax.imshow(img, cmap="gray", vmin=lo, vmax=hi, origin="upper")  # row 0 at the top
            ax.set_xticks([])
            ax.set_yticks([])
            ax.set_title(f"{360.0 * i / a.views:.0f}°", fontsize=9)
        row[0].set_ylabel(name if len(name) < 28 else "…" + name[-27:], fontsize=8)
    fig.suptitle(f"fvr turntable, elevation {a.elevation:g}°, filter {a.filter}")
    fig.tight_layout()
    fig.savefig(a.output, dpi=100)
    print(f"wrote {a.output}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
