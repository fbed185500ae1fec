#!/usr/bin/env python3
"""Seed corpora of the fuzz targets, one folder per target under --out.

Seeds: the volumes of the data folder (whole when small, else their first 64 KiB: the header
and some data), the hostile files, volumes written by `fvr phantom` in each writable format,
tiny VTI/VTK files (tests/mutate_cli.py writes them), hand-written rotation files and option
strings, and the regression inputs of tests/fuzz/<target>/. Each seed is in the input layout
of its target (see fuzz/entry_*.cpp).

    make_corpus.py --fvr FVR --out DIR [--data DIR] [--hostile DIR] [--regressions DIR]
"""
import argparse
import hashlib
import re
import shutil
import struct
import subprocess
import sys
import tempfile
from pathlib import Path

sys.path.insert(0, str(Path(__file__).resolve().parent.parent / "tests"))
import mutate_cli  # noqa: E402  (tiny VTI/VTK writers)

# The extension lists of entry_header_check.cpp and entry_read.cpp (same first ten).
EXTS = [".nrrd", ".nhdr", ".mha", ".mhd", ".nii", ".nii.gz", ".hdr", ".vtk", ".tif", ".tiff",
        ".vti", ".dcm"]
RAW_TYPES = ["int8", "uint8", "int16", "uint16", "int32", "uint32", "int64", "uint64", "float32",
             "float64"]
CAP = 65536


def ext_of(name):
    n = name.lower()
    return ".nii.gz" if n.endswith(".nii.gz") else Path(n).suffix


def file_input(ext, main, data=b""):
    """The layout of fuzz_header_check / fuzz_read: [ext][K u16][K bytes: file][rest: data];
    K = 0xFFFF: the whole rest is the file."""
    if len(main) >= 0xFFFF:
        return struct.pack("<BH", EXTS.index(ext), 0xFFFF) + main
    return struct.pack("<BH", EXTS.index(ext), len(main)) + main + data[:CAP]


def raw_input(type_name, dims, data, big_endian=False, header=b"", spacing_code=15):
    """The layout of fuzz_raw: type, flags, header bytes, dims (int32), spacing codes, file."""
    return (struct.pack("<BBH3i3B", RAW_TYPES.index(type_name), int(big_endian), len(header),
                        *dims, spacing_code, spacing_code, spacing_code) + header + data)


def detach_to_data_raw(text):
    """A detached header pointing at data.raw (the entry writes the data part there)."""
    text = re.sub(rb"(?m)^(data file: ).*$", rb"\1data.raw", text)
    return re.sub(rb"(?m)^(ElementDataFile = ).*$", rb"\1data.raw", text)


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("--fvr", required=True)
    ap.add_argument("--out", required=True)
    ap.add_argument("--data", default="")
    ap.add_argument("--hostile", default="")
    ap.add_argument("--regressions", default="")
    a = ap.parse_args()
    out = Path(a.out)
    shutil.rmtree(out, ignore_errors=True)
    seeds = {}

    def add(target, blob):
        d = out / target
        d.mkdir(parents=True, exist_ok=True)
        (d / hashlib.sha1(blob).hexdigest()[:16]).write_bytes(blob)
        seeds[target] = seeds.get(target, 0) + 1

    def add_file(ext, main, data=b""):
        for t in ("fuzz_header_check", "fuzz_read"):
            if t == "fuzz_header_check" and ext in (".vti", ".dcm"):
                continue
            add(t, file_input(ext, main, data))

    # Real volumes and hostile files.
    files = []
    for root in (a.data, a.hostile):
        if root and Path(root).is_dir():
            files += sorted(p for p in Path(root).rglob("*") if p.is_file())
    for p in files:
        ext = ext_of(p.name)
        if ext not in EXTS:
            continue
        b = p.read_bytes()
        if ext == ".dcm" and any(ext_of(q.name) == ".dcm" for q in files if q < p):
            continue  # one DICOM slice is enough
        head = b[:CAP]
        if ext == ".vti":
            add("fuzz_vti", b if len(b) <= 131072 else b[:131072])
        if ext in (".nhdr", ".mhd"):
            m = re.search(rb"(?m)^(?:data file: |ElementDataFile = )(\S+)\s*$", b)
            data = b""
            if m and (p.parent / m.group(1).decode("latin-1")).is_file():
                data = (p.parent / m.group(1).decode("latin-1")).read_bytes()
            add_file(ext, b, data)  # as written (its data file missing in the scratch folder)
            add_file(ext, detach_to_data_raw(b), data)
        else:
            add_file(ext, head)

    # Volumes written by fvr in each format it writes, and tiny VTI/VTK files.
    with tempfile.TemporaryDirectory() as tmp:
        for ext in (".nrrd", ".nhdr", ".mha", ".mhd", ".nii", ".nii.gz", ".tif"):
            f = Path(tmp) / ("p" + ext)
            r = subprocess.run([a.fvr, "phantom", "shepp-logan", "--size", "8", "-q", "-o", str(f)],
                               capture_output=True, text=True)
            if r.returncode != 0:
                print("make_corpus: fvr phantom -o p%s failed: %s" % (ext, r.stderr.strip()))
                continue
            b = f.read_bytes()
            if ext in (".nhdr", ".mhd"):
                m = re.search(rb"(?m)^(?:data file: |ElementDataFile = )(\S+)\s*$", b)
                data = (Path(tmp) / m.group(1).decode()).read_bytes() if m else b""
                add_file(ext, detach_to_data_raw(b), data)
            else:
                add_file(ext, b)
    for name, b in mutate_cli.tiny_vti_files().items():
        add("fuzz_vti", b)
        add_file(".vti", b)
    for name, b in mutate_cli.tiny_vtk_files().items():
        add_file(".vtk", b)

    # Raw layouts.
    small8 = Path(a.hostile) / "small8.raw" if a.hostile else None
    if small8 and small8.is_file():
        add("fuzz_raw", raw_input("uint8", (8, 8, 8), small8.read_bytes()))
    vals = mutate_cli.tiny_values(120)
    add("fuzz_raw", raw_input("float32", (6, 5, 4), struct.pack("<120f", *vals)))
    add("fuzz_raw", raw_input("float64", (6, 5, 4), struct.pack(">120d", *vals), True))
    add("fuzz_raw", raw_input("int16", (6, 5, 4), struct.pack(">120h", *map(int, vals)), True,
                              b"H" * 16, 7))
    add("fuzz_raw", raw_input("uint16", (2, 3, 4), struct.pack("<24H", *range(24))))
    add("fuzz_raw", raw_input("int64", (1, 1, 3), struct.pack("<3q", -1, 0, 1)))

    # Rotation files.
    for text in ["1 0 0 0 1 0 0 0 1\n",
                 "# two views\n1 0 0 0 1 0 0 0 1\n0 0 1 1 0 0 0 1 0\n",
                 "1,0,0, 0,1,0, 0,0,1  # comma separated\r\n",
                 "0.7071067811865476 0 0.7071067811865476\n0 1 0\n-0.7071067811865476 0 "
                 "0.7071067811865476\n",
                 "1 0 0 0 1 0 0 0 -1\n", "1 0 0 0 1 0 0 0\n", "1e0 0e0 0 0 1 0 0 0 1.000000"]:
        add("fuzz_rotations", text.encode())

    # Option strings: [parser][list counts][text] (see entry_options.cpp).
    opts = {0: ["trilinear", "kb", "kb:6", "kb:8:18.5", "sinc:7", "hamming-sinc:5", "cubic",
                "nearest", "Kaiser-Bessel:16:80"],
            1: ["auto", "auto:1,99", "percentile:0,100", "window:2,1", "scale:0.5",
                "window:1e-3,-4"],
            2: ["cpu", "cuda", "gpu"], 3: ["fourier", "raycast", "ray"],
            4: ["automatic", "linear", "bricked"],
            5: ["1,2,3", "0.5", "1e3, -2"], 6: ["64x64", "512", "1,2,3"], 7: ["1e-3", " 4 "],
            8: ["phantom:gaussians", "phantom:shepp-logan:64"],
            9: ["fourier\0cpu\0kb:6\x0032x24\x000.5,1\x001,2,3\0linear\x002\x000.5\x002",
                "raycast\0cpu\0trilinear\0\0\0\0automatic\x001.5\x001\x000"]}
    for which, texts in opts.items():
        for t in texts:
            add("fuzz_options", bytes([which, 1 | (3 << 2) | 16]) + t.encode())

    # Regression inputs: every crash found so far.
    if a.regressions and Path(a.regressions).is_dir():
        for d in sorted(Path(a.regressions).iterdir()):
            for f in sorted(d.glob("*")) if d.is_dir() else []:
                if f.is_file():
                    add(d.name, f.read_bytes())
    print("make_corpus: " + ", ".join("%s %d" % kv for kv in sorted(seeds.items())))


if __name__ == "__main__":
    main()
