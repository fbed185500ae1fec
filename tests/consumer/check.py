"""The installed Python package: one view of a Gaussian phantom against its exact projection.

python3 check.py [PREFIX]: fails unless fvr is imported from under PREFIX (when given) and the
relative L2 error is below 1e-3 (the default kb:5 at pad 2 reaches ~3e-5 here).
"""
import sys

import numpy as np

import fvr

if len(sys.argv) > 1 and not fvr.__file__.startswith(sys.argv[1]):
    sys.exit(f"fvr imported from {fvr.__file__}, not from under {sys.argv[1]}")
ph = fvr.make_phantom("gaussians", 32)
r = fvr.Renderer(fvr.sample_phantom(ph, 32))
img = r.render(np.eye(3))
ref = fvr.analytic_projection(ph, np.eye(3), r.detector)
err = float(np.linalg.norm(img - ref) / np.linalg.norm(ref))
print(f"python: fvr from {fvr.__file__}, rel. L2 error {err:.3g} (limit 1e-3)")
sys.exit(0 if err < 1e-3 else 1)
