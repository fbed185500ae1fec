"""Reference counts and memory over many calls; the lifetime of arrays without copies."""
import gc
import sys
import tracemalloc

import numpy as np
import pytest

import fvr


def rss_bytes():
    with open("/proc/self/statm") as f:
        return int(f.read().split()[1]) * 4096


@pytest.fixture(scope="module")
def small():
    ph = fvr.make_phantom("shepp-logan", 16)
    return fvr.sample_phantom(ph, 16)


def test_refcounts_stable(small):
    a = small.array.copy()
    rot = fvr.rotation_from_azimuth_elevation(10, 10)
    views = fvr.turntable(3)
    before = (sys.getrefcount(a), sys.getrefcount(rot), sys.getrefcount(views))
    r = fvr.Renderer(a, threads=1)
    out = np.empty(r.shape, np.float32)
    out_ref = sys.getrefcount(out)
    for _ in range(200):
        r.render(rot)
        r.render(views)
        r.render(rot, out=out)
    # The renderer keeps no reference to the volume: it need not outlive it.
    assert (sys.getrefcount(a), sys.getrefcount(rot), sys.getrefcount(views)) == before
    assert sys.getrefcount(out) == out_ref


def test_volume_view_keeps_volume_alive():
    vol = fvr.sample_phantom(fvr.make_phantom("shepp-logan", 12), 12)
    ref = vol.array.copy()
    a = vol.array
    del vol
    gc.collect()
    for _ in range(100):   # allocations that would reuse freed memory
        fvr.sample_phantom(fvr.make_phantom("shepp-logan", 12), 12)
    np.testing.assert_array_equal(a, ref)
    assert a.base is not None


def test_volume_freed_with_last_view():
    vol = fvr.sample_phantom(fvr.make_phantom("shepp-logan", 8), 8)
    a = vol.array
    refs = sys.getrefcount(vol)
    b = vol.array
    assert sys.getrefcount(vol) == refs + 1   # each view holds the Volume
    del a, b
    assert sys.getrefcount(vol) == refs - 1


def test_array_may_die_after_preparation(small):
    a = small.array.copy()
    r = fvr.Renderer(a, threads=1)
    ref = r.render(np.eye(3))
    del a
    gc.collect()
    np.testing.assert_array_equal(r.render(np.eye(3)), ref)


def test_no_growth_over_thousands_of_calls(small):
    r = fvr.Renderer(small, threads=1, size=16)
    rot = fvr.rotation_from_azimuth_elevation(33, 12)
    views = fvr.turntable(4, 5)
    out = np.empty(r.shape, np.float32)

    def work(n):
        for _ in range(n):
            r.render(rot)
            r.render(views)
            r.render(rot, out=out)

    work(300)  # warm up: allocator pools, FFTW wisdom
    tracemalloc.start()
    snap0 = tracemalloc.take_snapshot()
    rss0 = rss_bytes()
    work(3000)
    gc.collect()
    snap1 = tracemalloc.take_snapshot()
    rss1 = rss_bytes()
    tracemalloc.stop()
    grown = sum(s.size_diff for s in snap1.compare_to(snap0, "filename"))
    # 9000 calls returning ~6 KB arrays: a leak of one result per call would be 40+ MB.
    assert grown < 256 * 1024, grown
    assert rss1 - rss0 < 8 * 1024 * 1024, rss1 - rss0


def test_renderers_freed(small):
    rss0 = None
    for i in range(30):
        r = fvr.Renderer(small, threads=1, pad=4)
        r.render(np.eye(3))
        del r
        if i == 5:
            rss0 = rss_bytes()
    # Each renderer holds a 64^3 complex spectrum (~1 MB): 24 leaked ones would be 24 MB.
    assert rss_bytes() - rss0 < 8 * 1024 * 1024
