#!/usr/bin/env python3
"""The Python module's overhead per render call, against the C++ API on the same renderer.

One renderer (a small Gaussian phantom, so that the render itself is short) and one view; in
turns, `repeats` times:
  - C++:  Renderer._bench_cpp_loop(R, n): n calls of fvr::Renderer::render(R, out) timed in C++
          with a steady clock, no Python between the calls (same renderer, view, buffer size);
  - Python, out=: n calls of r.render(R, out=buf) (rotation parsing and validation, the checks
          of out, GIL release and re-acquisition, the lock);
  - Python, new array: n calls of r.render(R), which also allocates the (H, W) result.
The overhead per call is (Python time - C++ time) / n, from the minima over the repeats (the
least-disturbed runs) and from the medians. Target: under 10 us per call.

    PYTHONPATH=build/python python3 bench/python_overhead.py [--size 32] [--calls 2000]
        [--repeats 9] [--threads 1] [--backend cpu] [--method fourier] [--pixels N]
        [--json FILE]
"""
import argparse
import datetime
import json
import os
import platform
import statistics
import sys
import time

import numpy as np

import fvr


def cpu_name():
    try:
        with open("/proc/cpuinfo") as f:
            for line in f:
                if line.startswith("model name"):
                    return line.split(":", 1)[1].strip()
    except OSError:
        pass
    return platform.processor() or "unknown CPU"


def main():
    p = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    p.add_argument("--size", type=int, default=32, help="phantom voxels per side")
    p.add_argument("--calls", type=int, default=2000, help="calls per timed loop")
    p.add_argument("--repeats", type=int, default=9, help="timed loops of each kind")
    p.add_argument("--threads", type=int, default=1, help="CPU threads of the renderer")
    p.add_argument("--filter", default="trilinear")
    p.add_argument("--backend", default="cpu", choices=["cpu", "cuda"])
    p.add_argument("--method", default="fourier", choices=["fourier", "raycast"])
    p.add_argument("--pixels", type=int, default=0,
                   help="detector pixels per side (default: the volume's; raycast --pixels 1 "
                        "makes the render itself ~1 us, which isolates the call overhead)")
    p.add_argument("--json", help="also write the figures to this file")
    a = p.parse_args()

    ph = fvr.make_phantom("gaussians", a.size)
    vol = fvr.sample_phantom(ph, a.size)
    r = fvr.Renderer(vol, filter=a.filter, backend=a.backend, method=a.method,
                     threads=a.threads, size=a.pixels or None)
    rot = fvr.rotation_from_azimuth_elevation(30, 20)
    out = np.empty(r.shape, np.float32)

    # Validation: the three paths give the same image, and it is the phantom's projection.
    ref = r.render(rot)
    r.render(rot, out=out)
    assert np.array_equal(out, ref)
    exact = fvr.analytic_projection(ph, rot, r.detector)
    err = float(np.linalg.norm(ref - exact) / np.linalg.norm(exact))

    n = a.calls
    render = r.render

    def py_out():
        t0 = time.perf_counter()
        for _ in range(n):
            render(rot, out=out)
        return time.perf_counter() - t0

    def py_new():
        t0 = time.perf_counter()
        for _ in range(n):
            render(rot)
        return time.perf_counter() - t0

    def cpp():
        return r._bench_cpp_loop(rot, n)

    for f in (cpp, py_out, py_new):  # warm up caches, allocator pools, the CPU clock
        f()
    times = {"cpp": [], "py_out": [], "py_new": []}
    for _ in range(a.repeats):
        for name, f in (("cpp", cpp), ("py_out", py_out), ("py_new", py_new)):
            times[name].append(f() / n * 1e6)  # us per call

    best = {k: min(v) for k, v in times.items()}
    med = {k: statistics.median(v) for k, v in times.items()}
    result = {
        "date": datetime.date.today().isoformat(),
        "device": f"{cpu_name()}, {os.cpu_count()} cores" if a.backend == "cpu" else fvr.build_info(),
        "python": sys.version.split()[0],
        "renderer": r.description,
        "image": list(r.shape),
        "calls": n,
        "repeats": a.repeats,
        "relative_l2_vs_analytic": err,
        "us_per_call_min": best,
        "us_per_call_median": med,
        "overhead_us_min": {"out": best["py_out"] - best["cpp"], "new": best["py_new"] - best["cpp"]},
        "overhead_us_median": {"out": med["py_out"] - med["cpp"], "new": med["py_new"] - med["cpp"]},
    }
    print(f"device   {result['device']}")
    print(f"renderer {r.description}, image {r.shape[1]}x{r.shape[0]}, Python {result['python']}")
    print(f"check    relative L2 vs analytic {err:.2e}; out= and new-array paths identical")
    print(f"{n} calls x {a.repeats} repeats, us per call     min      median")
    for k, label in (("cpp", "C++ Renderer::render"), ("py_out", "Python render(R, out=buf)"),
                     ("py_new", "Python render(R)")):
        print(f"  {label:<28} {best[k]:9.2f} {med[k]:9.2f}")
    o, m = result["overhead_us_min"], result["overhead_us_median"]
    print(f"overhead, out=          {o['out']:9.2f} {m['out']:9.2f}")
    print(f"overhead, new array     {o['new']:9.2f} {m['new']:9.2f}")
    met = max(o["out"], o["new"]) < 10
    print(f"target < 10 us per call: {'met' if met else 'NOT met'}")
    if a.json:
        with open(a.json, "w") as f:
            json.dump(result, f, indent=2)
    return 0


if __name__ == "__main__":
    sys.exit(main())
