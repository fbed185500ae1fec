"""The CUDA backend through Python: device output without a host round trip, PyTorch and CuPy
tensors in and out (DLPack, CUDA array interface), checked against the CPU backend. Skipped
where no GPU, no PyTorch or no CuPy is present."""
import gc

import numpy as np
import pytest

import fvr
from conftest import rel_l2
from tolerances import BATCH_VS_SINGLE, GPU_VS_CPU

pytestmark = pytest.mark.skipif(not fvr.has_cuda or not fvr.backend_available("cuda"),
                                reason="no CUDA backend or no GPU")


def _torch():
    torch = pytest.importorskip("torch")
    if not torch.cuda.is_available():
        pytest.skip("PyTorch sees no GPU")
    return torch


def _cupy():
    cupy = pytest.importorskip("cupy")
    try:
        cupy.cuda.runtime.getDeviceCount()
    except Exception as e:  # noqa: BLE001 (CuPy without a usable driver)
        pytest.skip(f"CuPy sees no GPU: {e}")
    return cupy


VIEWS = np.stack([fvr.rotation_from_azimuth_elevation(a, e, r)
                  for a, e, r in [(30, 20, 0), (75, -35, 10), (142, 12, -25), (205, 48, 5)]])


@pytest.fixture(scope="module")
def volume():
    ph = fvr.make_phantom("gaussians", 48)
    return fvr.sample_phantom(ph, 48)


@pytest.fixture(scope="module", params=["fourier", "raycast"])
def pair(request, volume):
    """(cuda renderer, cpu renderer, cpu reference images of VIEWS)."""
    kw = {"filter": "kb:6"} if request.param == "fourier" else {}
    gpu = fvr.Renderer(volume, backend="cuda", method=request.param, **kw)
    cpu = fvr.Renderer(volume, backend="cpu", method=request.param, **kw)
    return gpu, cpu, cpu.render(VIEWS)


def test_cuda_matches_cpu(pair):
    gpu, cpu, ref = pair
    assert gpu.renders_to_device and gpu.detector == cpu.detector
    assert "cuda" in gpu.description
    host = gpu.render(VIEWS)
    for i in range(len(VIEWS)):
        assert rel_l2(host[i], ref[i]) < GPU_VS_CPU
        assert rel_l2(gpu.render(VIEWS[i]), ref[i]) < GPU_VS_CPU


def test_device_array(pair):
    gpu, _, ref = pair
    dev = gpu.render(VIEWS, device="cuda")
    assert isinstance(dev, fvr.DeviceArray)
    assert dev.shape == (len(VIEWS),) + gpu.shape and dev.dtype == np.float32
    assert dev.__dlpack_device__() == (2, 0)
    cai = dev.__cuda_array_interface__
    assert cai["typestr"] == "<f4" and cai["data"][0] == dev.ptr and cai["shape"] == dev.shape
    host = dev.numpy()
    assert rel_l2(host, gpu.render(VIEWS)) <= BATCH_VS_SINGLE
    np.testing.assert_array_equal(np.asarray(dev), host)
    one = gpu.render(VIEWS[0], device="cuda")
    assert one.shape == gpu.shape
    assert rel_l2(one.numpy(), ref[0]) < GPU_VS_CPU


def test_torch_from_dlpack_and_lifetime(pair):
    torch = _torch()
    gpu, _, ref = pair
    dev = gpu.render(VIEWS, device="cuda")
    t = torch.from_dlpack(dev)
    assert t.is_cuda and t.dtype == torch.float32 and tuple(t.shape) == dev.shape
    assert t.data_ptr() == dev.ptr  # no copy
    del dev
    gc.collect()
    torch.empty(64 << 20, dtype=torch.uint8, device="cuda")  # churn the allocator
    host = t.cpu().numpy()
    for i in range(len(VIEWS)):
        assert rel_l2(host[i], ref[i]) < GPU_VS_CPU
    t2 = torch.as_tensor(gpu.render(VIEWS[0], device="cuda"), device="cuda")  # CUDA array interface
    assert rel_l2(t2.cpu().numpy(), ref[0]) < GPU_VS_CPU


def test_torch_out_and_inputs(pair, volume):
    torch = _torch()
    gpu, _, ref = pair
    h, w = gpu.shape
    out = torch.full((len(VIEWS), h, w), float("nan"), device="cuda")
    assert gpu.render(VIEWS, out=out) is out
    host = out.cpu().numpy()
    for i in range(len(VIEWS)):
        assert rel_l2(host[i], ref[i]) < GPU_VS_CPU
    s = torch.cuda.Stream()
    with torch.cuda.stream(s):
        one = torch.full((h, w), float("nan"), device="cuda")
        gpu.render(torch.tensor(VIEWS[1], device="cuda"), out=one)  # rotations on the GPU too
    torch.cuda.synchronize()
    assert rel_l2(one.cpu().numpy(), ref[1]) < GPU_VS_CPU
    # A CUDA tensor as the volume (copied to the host first) gives the same images.
    r2 = fvr.Renderer(torch.from_numpy(volume.array.copy()).cuda(), backend="cuda",
                      filter="kb:6")
    assert rel_l2(r2.render(VIEWS[2]), fvr.Renderer(volume, filter="kb:6").render(VIEWS[2])) < GPU_VS_CPU
    with pytest.raises(fvr.Error, match="float32"):
        gpu.render(VIEWS[0], out=torch.zeros((h, w), dtype=torch.float64, device="cuda"))
    with pytest.raises(fvr.Error, match="C-contiguous"):
        gpu.render(VIEWS[0], out=torch.zeros((w, h), device="cuda").t())
    with pytest.raises(fvr.Error, match="out has shape"):
        gpu.render(VIEWS, out=torch.zeros((h, w), device="cuda"))
    with pytest.raises(fvr.Error, match="out must be a NumPy array"):
        gpu.render(VIEWS[0], out=torch.zeros((h, w)))  # a CPU tensor
    keep = torch.full((2, h, w), -3.0, device="cuda")
    with pytest.raises(fvr.Error, match="view 1"):
        gpu.render(np.stack([VIEWS[0], 2 * VIEWS[1]]), out=keep)
    assert bool((keep == -3.0).all())


def test_cpu_backend_refuses_device_output(volume):
    torch = _torch()
    cpu = fvr.Renderer(volume)
    with pytest.raises(fvr.Error, match="host memory only"):
        cpu.render(VIEWS[0], out=torch.zeros(cpu.shape, device="cuda"))
    with pytest.raises(fvr.Error, match="host memory only"):
        cpu.render(VIEWS[0], device="cuda")


def test_cupy_in_and_out(pair):
    cupy = _cupy()
    gpu, _, ref = pair
    dev = gpu.render(VIEWS, device="cuda")
    c = cupy.from_dlpack(dev)
    assert c.data.ptr == dev.ptr and c.shape == dev.shape
    c2 = cupy.asarray(gpu.render(VIEWS, device="cuda"))  # CUDA array interface
    for i in range(len(VIEWS)):
        assert rel_l2(cupy.asnumpy(c[i]), ref[i]) < GPU_VS_CPU
        assert rel_l2(cupy.asnumpy(c2[i]), ref[i]) < GPU_VS_CPU
    with cupy.cuda.Stream(non_blocking=True):
        # The fill is queued on this stream; render() waits for it (the interface's stream).
        out = cupy.full((len(VIEWS),) + gpu.shape, cupy.nan, dtype=cupy.float32)
        gpu.render(cupy.asarray(VIEWS), out=out)
        host = cupy.asnumpy(out)
    for i in range(len(VIEWS)):
        assert rel_l2(host[i], ref[i]) < GPU_VS_CPU


def test_device_memory_is_returned(pair):
    torch = _torch()
    gpu, _, _ = pair
    torch.cuda.synchronize()
    free0 = torch.cuda.mem_get_info()[0]
    for _ in range(300):
        t = torch.from_dlpack(gpu.render(VIEWS, device="cuda"))
        del t
        d = gpu.render(VIEWS, device="cuda")
        del d
    gc.collect()
    free1 = torch.cuda.mem_get_info()[0]
    # 600 arrays of ~150 KB each: a leak of every one would be ~90 MB.
    assert free0 - free1 < 32 << 20


def test_stream_ordering_torch(pair):
    """render(out=t, stream=s) is queued on s after what is there (a long matmul chain, then a
    NaN fill of t) without waiting on the host, and later work on s sees the images."""
    torch = _torch()
    gpu, _, ref = pair
    s = torch.cuda.Stream()
    out = torch.empty((len(VIEWS),) + gpu.shape, device="cuda", dtype=torch.float32)
    a = torch.randn(2048, 2048, device="cuda")
    with torch.cuda.stream(s):
        for _ in range(20):
            a = a @ a / 50.0  # keeps s busy for a while
        out.fill_(float("nan"))
        gpu.render(VIEWS, out=out, stream=s)
        copy = out.clone()  # queued on s: after the views
    s.synchronize()
    got = copy.cpu().numpy()
    for i in range(len(VIEWS)):
        assert rel_l2(got[i], ref[i]) < GPU_VS_CPU
    # A CuPy-style object (.ptr) and a plain int are streams too.
    class Ptr:
        ptr = s.cuda_stream
    gpu.render(VIEWS, out=out, stream=Ptr())
    gpu.render(VIEWS, out=out, stream=s.cuda_stream)
    s.synchronize()
    assert rel_l2(out.cpu().numpy()[0], ref[0]) < GPU_VS_CPU
    with pytest.raises(fvr.ArgumentError, match="stream"):
        gpu.render(VIEWS, device="cuda", stream=s)
    with pytest.raises(fvr.ArgumentError, match="stream"):
        gpu.render(VIEWS, out=out, stream="fast")


def test_devices(volume):
    n = fvr.cuda_device_count()
    assert n >= 1
    r = fvr.Renderer(volume, backend="cuda", device=n - 1)
    d = r.render(VIEWS[0], device="cuda")
    assert d.__dlpack_device__() == (2, n - 1)
    with pytest.raises(fvr.DeviceError, match="no CUDA device"):
        fvr.Renderer(volume, backend="cuda", device=n)
    with pytest.raises(fvr.ArgumentError, match="device"):
        fvr.Renderer(volume, backend="cuda", device=-1)
