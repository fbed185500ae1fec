"""fvr: Fourier volume rendering of parallel X-ray projections (line integrals) of 3D volumes.

    import fvr
    vol = fvr.read_volume("head.nrrd")              # fvr.Volume: .array (nz, ny, nx) float32
    r = fvr.Renderer(vol, filter="kb:6")           # the plan: pad, compensate, 3D FFT, once
    img = r.render(fvr.rotation_from_azimuth_elevation(30, 20))   # (H, W) float32
    stack = r.render(fvr.turntable(36, 15))        # (36, H, W) float32

Conventions (exactly those of the C++ library, include/fvr/geometry.hpp):

- Arrays are in NumPy order: a volume is (nz, ny, nx), C-contiguous, x varying fastest, so
  ``array[k, j, i]`` is voxel (i, j, k); an image is (H, W) with ``image[b, a]`` the pixel (a, b)
  (row 0 first); a batch is (B, H, W).
- Every vector is in (x, y, z) order: spacing, origin, the rotation centre (continuous voxel
  indices (i, j, k)), and the rows and columns of a rotation matrix.
- A view is a rotation R (3x3, orthonormal, det +1): column 0 is the image u axis (columns of
  the image), column 1 the v axis (rows), column 2 the ray direction.
- Pixel values are line integrals in voxel value x length (length in the unit of the spacing).

Errors: every problem fvr detects raises a subclass of ``fvr.Error`` with the same one-line
message as the command line; the subclass is the category (the command's exit code tells the
same), and each is also the built-in exception of its kind: bad input is ``fvr.ArgumentError``
(also a ``ValueError`` and a ``TypeError``: a wrong argument type, value, count or name, or an
object that was never initialised) or ``fvr.FormatError`` (also a ``ValueError``: a malformed,
truncated or out-of-bounds file); ``fvr.FileError`` (also an ``OSError``: a file missing,
unreadable, not a regular file, outside its folder, or an output that would overwrite an
input); ``fvr.OutOfMemoryError`` (also a ``MemoryError``); ``fvr.DeviceError`` (also a
``RuntimeError``: a CUDA or cuFFT failure, or no usable GPU). A plain ``fvr.Error`` is an
internal failure. No input, file or call order kills the interpreter. Work in C++ (reading,
preparing, rendering, writing) runs with the GIL released.

GPU: with ``backend="cuda"``, ``render(rotations, device="cuda")`` returns a ``DeviceArray``
that PyTorch and CuPy take without a copy (``torch.from_dlpack``, ``cupy.from_dlpack``, or the
CUDA array interface), and ``render(rotations, out=tensor)`` writes into a CUDA tensor or CuPy
array in place. A volume or rotations given as CUDA arrays are first copied to the host.
"""
from . import _fvr
from ._fvr import *  # noqa: F401,F403  (the names of __all__)
from ._fvr import ArgumentError, Error, __version__  # noqa: F401

#: Every public name of the package (the stub fvr/_fvr.pyi declares each of them).
__all__ = sorted(name for name in dir(_fvr) if not name.startswith("_"))


def _to_host(array):
    """A NumPy copy of a CUDA array (PyTorch tensor, CuPy array) through its own library."""
    module = type(array).__module__.split(".")[0]
    if module == "torch":
        return array.detach().cpu().numpy()
    if module == "cupy":
        import cupy  # noqa: PLC0415 (only for CuPy input)

        return cupy.asnumpy(array)
    raise ArgumentError(
        f"cannot copy a {type(array).__name__} from the GPU: pass a NumPy array, a PyTorch "
        "tensor or a CuPy array"
    )


def _volume_from_state(*state):
    """The inverse of Volume.__reduce__, for pickle and copy (a Python function: pickle finds
    it by module and name, which it cannot do for a function of the compiled module)."""
    return _fvr._volume_from_state(*state)
