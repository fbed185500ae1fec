#!/usr/bin/env python3
"""Mutation fuzz test of the fvr command (Python 3 standard library only; no clang needed).

For each format (NRRD .nrrd and .nhdr + raw, MetaImage .mha and .mhd + raw, NIfTI .nii and
.nii.gz, VTI, VTK legacy, TIFF) it takes seed files -- the real volumes of the data folder
when present (copied, never touched), small volumes made with `fvr phantom`, and tiny VTI/VTK
files written here -- applies seeded, deterministic mutations (byte flips and insertions in
the header, field values replaced by 0, -1, nan, inf, 1e300, huge integers, long strings,
deleted lines, truncation, garbage) and runs `fvr info` and `fvr render` on each, asserting:
no signal, no timeout, exit code 0 or that of a category of bad input, file access or memory
(3 to 6, fvr --help); a failure prints exactly one stderr line that
starts with "fvr: error:" and leaves no output and no staging entry; a success prints nothing
on stderr; the input is never modified; mutations that must fail do; garbage appended after
the data either fails or reads the same volume as the seed.

    mutate_cli.py FVR SCRATCH [--data DIR] [--seed S] [--count N] [--jobs J]
                  [--formats nrrd,mha,...] [--only FORMAT:INDEX] [--keep]

Exit status 1 on any failure; every failing case is printed with the command that replays it.
"""
import argparse
import base64
import concurrent.futures
import gzip
import hashlib
import os
import random
import re
import shutil
import struct
import subprocess
import sys
import time
import zlib
from pathlib import Path

FORMATS = ["nrrd", "nhdr", "mha", "mhd", "nii", "nii.gz", "vti", "vtk", "tif"]
WRITABLE = {"nrrd", "nhdr", "mha", "mhd", "nii", "nii.gz", "tif"}  # fvr phantom -o x.EXT
TEXT_HEADER = {"nrrd", "nhdr", "mha", "mhd", "vti", "vtk"}
DETACHED = {"nhdr", "mhd"}
SPECIAL_TEXT = ["0", "-1", "nan", "inf", "-inf", "1e300", "-1e300", "1e-300", "1e308", "1e12",
                "1e-12", "2147483648", "4294967296", "-2147483649", "18446744073709551617",
                "99999999999999999999999999999999", "0.0", "", "A" * 400, "9" * 5000]
SPECIAL_I16 = [0, -1, 1, 32767, -32768, 2, 7, 8]
SPECIAL_U32 = [0, 1, 0xFFFFFFFF, 0x7FFFFFFF, 0x80000000, 0xFFFF, 0x10000, 8]
SPECIAL_F32 = [0.0, -1.0, float("nan"), float("inf"), float("-inf"), 1e30, 1e-30, 3e38, -3e38]
TIMEOUT_S = 10.0


# ---- tiny files written here (also used by fuzz/make_corpus.py) --------------------------------

def tiny_values(n):
    """n smooth positive values (a Gaussian bump), as floats."""
    return [1.0 + 100.0 * 2.718281828 ** (-((i % 7) - 3) ** 2 / 4.0) for i in range(n)]


def tiny_vti_files():
    """A few 6 x 5 x 4 VTI files in the encodings fvr reads: {name: bytes}."""
    nx, ny, nz = 6, 5, 4
    vals = tiny_values(nx * ny * nz)
    f32 = struct.pack("<%df" % len(vals), *vals)
    i16be = struct.pack(">%dh" % len(vals), *[int(v) for v in vals])
    ext = "0 %d 0 %d 0 %d" % (nx - 1, ny - 1, nz - 1)

    def doc(root, image, array, inline="", appended=None):
        s = ('<?xml version="1.0"?>\n<VTKFile type="ImageData" version="1.0" %s>\n'
             '  <ImageData WholeExtent="%s" %s>\n    <Piece Extent="%s">\n'
             '      <PointData Scalars="v">\n        <DataArray Name="v" %s>%s</DataArray>\n'
             '      </PointData>\n    </Piece>\n  </ImageData>\n' % (root, ext, image, ext, array,
                                                                    inline)).encode()
        if appended is not None:
            s += b'  <AppendedData encoding="raw">\n   _' + appended + b"\n  </AppendedData>\n"
        return s + b"</VTKFile>\n"

    def zblocks(data, word, block=64):
        chunks = [data[i:i + block] for i in range(0, len(data), block)]
        comp = [zlib.compress(c) for c in chunks]
        head = struct.pack("<" + word * (3 + len(comp)), len(chunks), block, len(data) % block,
                           *[len(c) for c in comp])
        return head, b"".join(comp)

    out = {}
    out["b64.vti"] = doc('byte_order="LittleEndian" header_type="UInt32"',
                         'Origin="0 0 0" Spacing="0.5 1 2"', 'type="Float32" format="binary"',
                         base64.b64encode(struct.pack("<I", len(f32)) + f32).decode())
    head, body = zblocks(f32, "Q")
    out["zlib_appended.vti"] = doc(
        'byte_order="LittleEndian" header_type="UInt64" compressor="vtkZLibDataCompressor"',
        'Origin="1 2 3" Spacing="1 1 1"', 'type="Float32" format="appended" offset="0"',
        appended=head + body)
    head, body = zblocks(f32, "I", 100)
    out["zlib_b64.vti"] = doc(
        'byte_order="LittleEndian" header_type="UInt32" compressor="vtkZLibDataCompressor"',
        'Origin="0 0 0" Spacing="1 1 1"', 'type="Float32" format="binary"',
        base64.b64encode(head).decode() + base64.b64encode(body).decode())
    out["ascii_dir.vti"] = doc('byte_order="LittleEndian"',
                               'Origin="10 20 30" Spacing="1 1 1" Direction="0 -1 0 1 0 0 0 0 1"',
                               'type="UInt16" format="ascii"',
                               " ".join(str(int(v)) for v in vals))
    out["raw_be.vti"] = doc('byte_order="BigEndian" header_type="UInt32"',
                            'Origin="0 0 0" Spacing="1 1 1"',
                            'type="Int16" format="appended" offset="0"',
                            appended=struct.pack(">I", len(i16be)) + i16be)
    return out


def tiny_vtk_files():
    """6 x 5 x 4 VTK legacy STRUCTURED_POINTS files, binary float and ascii short."""
    nx, ny, nz = 6, 5, 4
    vals = tiny_values(nx * ny * nz)
    head = ("# vtk DataFile Version 3.0\ntiny\n%s\nDATASET STRUCTURED_POINTS\n"
            "DIMENSIONS %d %d %d\nSPACING 1 0.5 2\nORIGIN 0 0 0\nPOINT_DATA %d\n"
            "SCALARS scalars %s 1\nLOOKUP_TABLE default\n")
    binary = (head % ("BINARY", nx, ny, nz, len(vals), "float")).encode()
    binary += struct.pack(">%df" % len(vals), *vals) + b"\n"
    ascii_ = (head % ("ASCII", nx, ny, nz, len(vals), "short")).encode()
    ascii_ += ("\n".join(" ".join(str(int(v)) for v in vals[i:i + 6])
                         for i in range(0, len(vals), 6)) + "\n").encode()
    return {"binary.vtk": binary, "ascii.vtk": ascii_}


# ---- seeds --------------------------------------------------------------------------------------

class Seed:
    """One seed volume: the main file and the files it names (detached data), as bytes."""

    def __init__(self, fmt, name, main, extra=None, real=False):
        self.fmt, self.name, self.main, self.extra, self.real = fmt, name, main, extra or {}, real
        self.baseline = None  # stdout of `fvr info` on the unmutated seed
        self.baseline_image = None  # the samples of `fvr render` on it (render_command)


def named_data_files(main):
    """Names of the data files a detached NRRD or MetaImage header names (single, pattern,
    LIST), relative to its folder."""
    text = main.decode("latin-1")
    m = re.search(r"(?m)^(?:data file|datafile): *(.+?)\s*$", text)
    if m:
        value, rest = m.group(1), text[m.end():]
    else:
        m = re.search(r"(?m)^ElementDataFile *= *(.+?)\s*$", text)
        if not m:
            return []
        value, rest = m.group(1), text[m.end():]
    words = value.split()
    if words[0] == "LIST":
        return [l.strip() for l in rest.splitlines() if l.strip()]
    if len(words) >= 4 and "%" in words[0]:
        lo, hi, step = int(words[1]), int(words[2]), int(words[3])
        return [words[0] % i for i in range(lo, hi + 1, step)] if step > 0 else []
    return [value]


def make_seeds(fvr, scratch, data_dir, formats, problems):
    """Seeds per format; a generated seed that cannot be made is a problem (a finding), not a
    warning: the format would go untested while the run passes."""
    seeds = {f: [] for f in formats}
    if data_dir and Path(data_dir).is_dir():
        for p in sorted(Path(data_dir).rglob("*")):
            if not p.is_file():
                continue
            fmt = next((f for f in formats if p.name.lower().endswith("." + f)), None)
            if fmt == "nii" and p.name.lower().endswith(".nii.gz"):
                fmt = "nii.gz" if "nii.gz" in formats else None
            if fmt is None:
                continue
            main = p.read_bytes()
            extra = {}
            if fmt in DETACHED:
                names = named_data_files(main)
                if not names or not all((p.parent / n).is_file() for n in names):
                    continue
                extra = {n: (p.parent / n).read_bytes() for n in names}
            seeds[fmt].append(Seed(fmt, "data:" + p.relative_to(data_dir).as_posix(), main,
                                   extra, real=True))
    gen = Path(scratch) / "seeds"
    gen.mkdir(parents=True, exist_ok=True)
    for fmt in formats:
        if fmt in WRITABLE:
            out = gen / ("phantom." + fmt)
            r = subprocess.run([fvr, "phantom", "shepp-logan", "--size", "12", "-q", "-o", str(out)],
                               capture_output=True, text=True, timeout=60)
            if r.returncode != 0 or not out.exists():
                problems.append(("seed_not_made", "fvr phantom -o %s failed: %s" %
                                 (out.name, r.stderr.strip())))
                continue
            main = out.read_bytes()
            extra = {n: (gen / n).read_bytes() for n in named_data_files(main)
                     if (gen / n).is_file()} if fmt in DETACHED else {}
            seeds[fmt].append(Seed(fmt, "phantom." + fmt, main, extra))
        elif fmt == "vti":
            for name, b in tiny_vti_files().items():
                seeds[fmt].append(Seed(fmt, "tiny:" + name, b))
        elif fmt == "vtk":
            for name, b in tiny_vtk_files().items():
                seeds[fmt].append(Seed(fmt, "tiny:" + name, b))
    return seeds


# ---- mutations ----------------------------------------------------------------------------------

def header_end(fmt, b):
    """End of the header region of a main file (bytes that are not voxel data)."""
    if fmt in DETACHED:
        return len(b)
    if fmt == "nrrd":
        i = b.find(b"\n\n")
        return i + 2 if i >= 0 else min(len(b), 1024)
    if fmt == "mha":
        i = b.find(b"ElementDataFile")
        j = b.find(b"\n", i) if i >= 0 else -1
        return j + 1 if j >= 0 else min(len(b), 1024)
    if fmt == "vtk":
        i = b.find(b"LOOKUP_TABLE")
        j = b.find(b"\n", i) if i >= 0 else -1
        return j + 1 if j >= 0 else min(len(b), 1024)
    if fmt == "vti":
        i = b.find(b"<AppendedData")
        if i >= 0:
            j = b.find(b"_", i)
            return j + 1 if j >= 0 else i
        i = b.find(b"<DataArray")
        return min(len(b), (i if i >= 0 else 0) + 2048)
    if fmt == "nii":
        return min(len(b), 352)
    if fmt == "tif":
        return min(len(b), 4096)
    return min(len(b), 1024)


def data_end(fmt, b):
    """Truncating the main file before this offset loses data: the read must fail."""
    if fmt in DETACHED:
        return 0  # the header file: a cut may remove only a comment; not required to fail
    if fmt == "vti":
        i = b.rfind(b"</AppendedData>")
        if i >= 0:
            return len(b[:i].rstrip(b" \t\r\n"))
        i = b.rfind(b"</VTKFile>")
        return i if i >= 0 else len(b)
    if fmt == "vtk":
        return len(b.rstrip(b" \t\r\n"))
    return len(b)


def nifti_fields():
    """(offset, struct format) of the NIfTI-1 header fields worth breaking."""
    f = [(0, "<i"), (70, "<h"), (72, "<h"), (108, "<f"), (112, "<f"), (116, "<f"), (252, "<h"),
         (254, "<h")]
    f += [(40 + 2 * i, "<h") for i in range(8)]
    f += [(76 + 4 * i, "<f") for i in range(8)]
    f += [(256 + 4 * i, "<f") for i in range(6)]
    f += [(280 + 4 * i, "<f") for i in range(12)]
    return f


def special(fmtc, rng):
    if fmtc.endswith("h"):
        return struct.pack(fmtc, rng.choice(SPECIAL_I16))
    if fmtc.endswith("f"):
        return struct.pack(fmtc, rng.choice(SPECIAL_F32))
    return struct.pack(fmtc, rng.choice(SPECIAL_U32) & 0xFFFFFFFF if fmtc.endswith("I") else
                       rng.choice([0, -1, 1, 2147483647, -2147483648, 348, 540]))


def mutate_binary_field(fmt, b, rng):
    """A NIfTI header field or a TIFF IFD entry replaced by a special value."""
    b = bytearray(b)
    if fmt == "nii":
        off, fc = rng.choice(nifti_fields())
        v = special(fc, rng)
        b[off:off + len(v)] = v
        return bytes(b), "field@%d=%s" % (off, v.hex())
    # TIFF: walk the first IFD.
    bo = "<" if b[:2] == b"II" else ">"
    try:
        ifd = struct.unpack(bo + "I", b[4:8])[0]
        n = struct.unpack(bo + "H", b[ifd:ifd + 2])[0]
    except struct.error:
        return bytes(b), "field(none)"
    if n == 0 or ifd + 2 + 12 * n > len(b):
        return bytes(b), "field(none)"
    e = ifd + 2 + 12 * rng.randrange(n)
    part = rng.choice(["type", "count", "value"])
    if part == "type":
        v = struct.pack(bo + "H", rng.choice([0, 1, 3, 4, 5, 11, 12, 13, 16, 99, 0xFFFF]))
        b[e + 2:e + 4] = v
    elif part == "count":
        v = struct.pack(bo + "I", rng.choice(SPECIAL_U32))
        b[e + 4:e + 8] = v
    else:
        v = struct.pack(bo + "I", rng.choice(SPECIAL_U32 + [len(b), len(b) - 1, len(b) + 4096]))
        b[e + 8:e + 12] = v
    tag = struct.unpack(bo + "H", b[e:e + 2])[0]
    return bytes(b), "tiff-tag%d.%s=%s" % (tag, part, v.hex())


def mutate_text_field(b, end, rng):
    """A number (or a word) of the header replaced by a special value."""
    head = b[:end].decode("latin-1")
    nums = [m.span() for m in re.finditer(r"-?\d+(\.\d+)?([eE][-+]?\d+)?", head)]
    words = [m.span() for m in re.finditer(r"[A-Za-z_]{2,}", head)]
    pool = nums if nums and (not words or rng.random() < 0.8) else words
    if not pool:
        return b, "field(none)"
    s, e = rng.choice(pool)
    v = rng.choice(SPECIAL_TEXT)
    desc = "field %r@%d->%s" % (head[s:e][:20], s, (v if len(v) < 24 else "%s*%d" % (v[0], len(v))))
    return (head[:s] + v + head[e:]).encode("latin-1") + b[end:], desc


def mutate(seed, index, base_seed):
    """The index-th mutation of a seed: (main bytes, data bytes, kind, description)."""
    rng = random.Random("%d:%s:%s:%d" % (base_seed, seed.fmt, seed.name, index))
    fmt, main, extra = seed.fmt, seed.main, dict(seed.extra)
    kinds = ["flip", "insert", "field", "field", "truncate", "append", "garbage"]
    if fmt in TEXT_HEADER:
        kinds.append("delete_line")
    kind = rng.choice(kinds)
    # .nii.gz: header mutations go to the inflated stream (re-compressed), so that they reach
    # the NIfTI parser; truncation and garbage hit the gzip bytes themselves.
    gz = fmt == "nii.gz" and kind in ("flip", "insert", "field")
    work = gzip.decompress(main) if gz else main
    hfmt = "nii" if fmt == "nii.gz" else fmt
    end = header_end(hfmt, work)
    target = rng.choice(sorted(extra)) if extra and rng.random() < 0.3 else None
    if kind == "flip":
        b = bytearray(work)
        offs = [rng.randrange(end) for _ in range(rng.randint(1, 4))]
        for o in offs:
            b[o] ^= 1 << rng.randrange(8) if rng.random() < 0.7 else rng.randrange(1, 256)
        work, desc = bytes(b), "flip@" + ",".join(map(str, offs))
    elif kind == "insert":
        o = rng.randrange(end + 1)
        ins = bytes(rng.choice(b"\n\0\xff :=#-9.e ") for _ in range(rng.randint(1, 8)))
        work, desc = work[:o] + ins + work[o:], "insert@%d=%s" % (o, ins.hex())
    elif kind == "field":
        if hfmt in ("nii", "tif"):
            work, desc = mutate_binary_field(hfmt, work, rng)
        else:
            work, desc = mutate_text_field(work, end, rng)
    elif kind == "delete_line":
        lines = work[:end].split(b"\n")
        k = rng.randrange(max(1, len(lines) - 1))
        work = b"\n".join(lines[:k] + lines[k + 1:]) + work[end:]
        desc = "delete_line %d" % (k + 1)
    elif kind == "truncate":
        if target:
            data = extra[target]
            cut = rng.randrange(len(data))
            extra[target] = data[:cut]
            return main, extra, kind, "truncate %s@%d/%d" % (target, cut, len(data)), True
        cut = rng.randrange(1, len(main))
        return (main[:cut], extra, kind, "truncate@%d/%d" % (cut, len(main)),
                cut < data_end(fmt, main))
    elif kind == "append":
        junk = bytes(rng.randrange(256) for _ in range(rng.randint(1, 64)))
        if target:
            extra[target] += junk
            return main, extra, kind, "append %d bytes to %s" % (len(junk), target), False
        return main + junk, extra, kind, "append %d bytes" % len(junk), False
    else:  # garbage: the start of the file overwritten with random bytes
        n = min(len(main), rng.randint(16, 64))
        junk = bytes(rng.randrange(256) for _ in range(n))
        return junk + main[n:], extra, kind, "garbage first %d bytes" % n, True
    if gz:
        work = gzip.compress(work, mtime=0)
    return work, extra, kind, desc, False


# ---- running ------------------------------------------------------------------------------------

def run(cmd, cwd):
    env = dict(os.environ, OMP_NUM_THREADS="1")
    try:
        r = subprocess.run(cmd, cwd=cwd, capture_output=True, timeout=TIMEOUT_S, env=env)
        return r.returncode, r.stdout.decode("utf-8", "replace"), r.stderr.decode("utf-8", "replace")
    except subprocess.TimeoutExpired:
        return None, "", ""


def volume_lines(info_out):
    """The lines of `fvr info` that describe the volume read (not the path, memory, build)."""
    out = []
    for line in info_out.splitlines():
        if line.startswith("detector:"):
            break
        if not line.startswith("input:"):
            out.append(line)
    return out


def render_command(fvr, name, seed):
    cmd = [fvr, "render", name, "--size", "16", "-q", "-o", "out.nrrd"]
    if seed.real:
        cmd += ["--method", "raycast"]  # real volumes: keep the run cheap
    return cmd


def nrrd_samples(path):
    """The float32 samples of the attached raw NRRD that `fvr render` writes, read here (no fvr
    code); None when the file is not that."""
    try:
        b = Path(path).read_bytes()
    except OSError:
        return None
    end = b.find(b"\n\n")
    head = b[:end].decode("latin-1") if end >= 0 else ""
    if not re.search(r"(?m)^type: *float", head) or not re.search(r"(?m)^encoding: *raw", head):
        return None
    order = ">" if re.search(r"(?m)^endian: *big", head) else "<"
    data = b[end + 2:]
    return struct.unpack(order + "%df" % (len(data) // 4), data[:len(data) // 4 * 4])


# Two renders of one volume in two processes may differ in float rounding (FFTW may plan the
# transforms differently under load); anything above this is another volume.
SAME_RENDER = 1e-6


def same_samples(a, b):
    if a is None or b is None or len(a) != len(b):
        return False
    num = sum((x - y) ** 2 for x, y in zip(a, b))
    den = sum(y * y for y in b)
    return num <= SAME_RENDER ** 2 * den


def sha(path):
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()


def check_run(what, rc, out, err, failures):
    if rc is None:
        failures.append(("timeout", "%s ran past %g s" % (what, TIMEOUT_S)))
        return
    if rc < 0:
        failures.append(("signal", "%s died of signal %d: %s" % (what, -rc, err.strip()[-200:])))
        return
    if rc > 127:
        failures.append(("exit_code", "%s exit %d" % (what, rc)))
    elif rc in (1, 2):  # a damaged file is bad input (3 to 6), never internal (1) or usage (2)
        failures.append(("exit_code", "%s exit %d: %s" % (what, rc, err.strip()[-200:])))
    if rc != 0:
        lines = err.splitlines()
        if len(lines) != 1 or not lines[0].startswith("fvr: error:"):
            failures.append(("stderr_not_one_error_line",
                             "%s exit %d, stderr %d lines: %r" % (what, rc, len(lines), err[:300])))
    elif err.strip():
        failures.append(("stderr_on_success", "%s exit 0 with stderr %r" % (what, err[:300])))


def run_case(fvr, job, seed, main, extra, want_fail, info_only_baseline=False):
    """Runs info (and render) on one input in folder `job`; returns (failures, info rc)."""
    job.mkdir(parents=True)
    ext = "nii.gz" if seed.fmt == "nii.gz" else seed.fmt
    name = "in." + ext
    (job / name).write_bytes(main)
    for n, b in extra.items():
        (job / n).parent.mkdir(parents=True, exist_ok=True)
        (job / n).write_bytes(b)
    before = {p.relative_to(job).as_posix(): sha(p) for p in job.rglob("*") if p.is_file()}
    failures = []
    rc, out, err = run([fvr, "info", name], job)
    if info_only_baseline:
        image = None
        if rc == 0 and run(render_command(fvr, name, seed), job)[0] == 0:
            image = nrrd_samples(job / "out.nrrd")
        return rc, out, err, image
    check_run("info", rc, out, err, failures)
    if rc == 0 and want_fail:
        failures.append(("exit0_on_broken_input", "info exit 0 on an input that must fail"))
    if rc == 0 and seed.baseline is not None and want_fail is None:
        got, base = volume_lines(out), volume_lines(seed.baseline)
        if got != base:
            failures.append(("garbage_changed_data", "info after appended garbage differs from "
                             "the seed's: %r" % [l for l in got if l not in base][:3]))
    # render: always after a successful info, and for one failure in ten (the same reader, but
    # the render path has its own checks).
    render = rc == 0 or random.Random(str(job)).random() < 0.1
    if render:
        rc2, out2, err2 = run(render_command(fvr, name, seed), job)
        check_run("render", rc2, out2, err2, failures)
        if rc2 == 0 and want_fail:
            failures.append(("exit0_on_broken_input", "render exit 0 on an input that must fail"))
        # Garbage after the data that is accepted must leave the volume as it was: its voxels,
        # not only the header lines info prints (compared above).
        if rc2 == 0 and want_fail is None and seed.baseline_image is not None and not \
                same_samples(nrrd_samples(job / "out.nrrd"), seed.baseline_image):
            failures.append(("garbage_changed_data", "render after appended garbage differs from "
                             "the seed's render"))
        if rc2 not in (0, None) and (job / "out.nrrd").exists():
            failures.append(("output_left", "render failed but out.nrrd exists"))
    after = {p.relative_to(job).as_posix(): p for p in job.rglob("*")}
    for n, h in before.items():
        if n not in after or sha(after[n]) != h:
            failures.append(("input_modified", "%s changed by fvr" % n))
    left = [n for n in after if n not in before and not (n == "out.nrrd" and render and rc2 == 0)]
    if left:
        kind = "staging_left" if any(".tmp-" in n for n in left) else "files_left"
        failures.append((kind, "left behind: %s" % ", ".join(sorted(left))))
    return failures, rc


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n")[0])
    ap.add_argument("fvr")
    ap.add_argument("scratch")
    ap.add_argument("--data", default=os.environ.get("FVR_DATA_DIR", ""),
                    help="folder of real volumes (seeds; never modified)")
    ap.add_argument("--seed", type=int, default=1)
    ap.add_argument("--count", type=int, default=200, help="mutations per format")
    ap.add_argument("--jobs", type=int, default=2)
    ap.add_argument("--formats", default=",".join(FORMATS))
    ap.add_argument("--only", help="FORMAT:INDEX, one mutation (with --keep to look at it)")
    ap.add_argument("--keep", action="store_true", help="keep the folders of failing cases")
    ap.add_argument("--show", type=int, default=5, help="failing cases printed per kind")
    ap.add_argument("--log", help="write every case (format, index, seed, mutation, info exit "
                    "code, findings) to this TSV file")
    a = ap.parse_args()
    if os.environ.get("FVR_DATA_DIR"):
        a.data = os.environ["FVR_DATA_DIR"]
    fvr = os.path.abspath(a.fvr)
    scratch = Path(a.scratch).resolve()
    shutil.rmtree(scratch, ignore_errors=True)
    scratch.mkdir(parents=True)
    formats = [f for f in a.formats.split(",") if f]
    only = None
    if a.only:
        f, i = a.only.rsplit(":", 1)
        formats, only = [f], int(i)
    t0 = time.time()
    data_sums = {}
    if a.data and Path(a.data).is_dir():
        data_sums = {p: sha(p) for p in Path(a.data).rglob("*") if p.is_file() and
                     any(p.name.lower().endswith("." + f) for f in FORMATS)}
    problems = []
    seeds = make_seeds(fvr, scratch, a.data, formats, problems)
    seed_sums = {(s.fmt, s.name): hashlib.sha256(s.main).hexdigest()
                 for f in formats for s in seeds[f]}

    # Baselines (the unmutated seeds must read and render), in parallel, and the case list.
    def baseline(item):
        f, k, s = item
        return run_case(fvr, scratch / "base" / f / str(k), s, s.main, s.extra, None,
                        info_only_baseline=True)

    all_seeds = [(f, k, s) for f in formats for k, s in enumerate(seeds[f])]
    with concurrent.futures.ThreadPoolExecutor(max_workers=max(1, a.jobs)) as pool:
        baselines = dict(zip([(f, k) for f, k, _ in all_seeds], pool.map(baseline, all_seeds)))
    cases, unreadable = [], []
    for f in formats:
        for k, s in enumerate(seeds[f]):
            rc, out, err, image = baselines[(f, k)]
            if rc == 0 and image is None:
                unreadable.append(("seed_does_not_render", "%s/%s" % (f, s.name)))
            if rc == 0:
                s.baseline, s.baseline_image = out, image
            else:
                unreadable.append(("seed_does_not_read", "%s/%s: %s" % (f, s.name, err.strip())))
        if not seeds[f]:
            unreadable.append(("no_seeds", "no seed for format %s: it would go untested" % f))
            continue
        for i in range(a.count) if only is None else [only]:
            cases.append((f, i, seeds[f][i % len(seeds[f])]))

    def one(case):
        f, i, s = case
        main_b, extra_b, kind, desc, must_fail = mutate(s, i // len(seeds[f]), a.seed)
        want = True if must_fail else (None if kind == "append" else False)
        job = scratch / "jobs" / f.replace(".", "_") / str(i)
        t = time.time()
        failures, rc = run_case(fvr, job, s, main_b, extra_b, want)
        durations[(f, s.name)] = durations.get((f, s.name), 0.0) + time.time() - t
        if not (failures and a.keep):
            shutil.rmtree(job, ignore_errors=True)
        return f, i, s, kind, desc, failures, rc

    results, durations = [], {}
    with concurrent.futures.ThreadPoolExecutor(max_workers=max(1, a.jobs)) as pool:
        for r in pool.map(one, cases):
            results.append(r)

    if a.log:
        with open(a.log + ".times", "w") as f:
            for (fm, name), d in sorted(durations.items(), key=lambda kv: -kv[1]):
                f.write("%s\t%s\t%.1f\n" % (fm, name, d))
        with open(a.log, "w") as f:
            for fm, i, sd, kind, desc, failures, rc in results:
                f.write("\t".join([fm, str(i), sd.name, kind, desc, str(rc),
                                   "; ".join("%s: %s" % x for x in failures)]) + "\n")

    # The seeds and the real data must be unchanged.
    extra = list(problems) + list(unreadable)
    for f in formats:
        for s in seeds[f]:
            if hashlib.sha256(s.main).hexdigest() != seed_sums[(s.fmt, s.name)]:
                extra.append(("seed_modified", "%s/%s" % (f, s.name)))
    for p, h in data_sums.items():
        if sha(p) != h:
            extra.append(("seed_modified", "data file %s changed" % p))

    # Summary.
    print("mutate_cli: %d mutations, seed %d, %.1f s, %d workers" %
          (len(results), a.seed, time.time() - t0, a.jobs))
    print("%-8s %6s %7s %7s %8s  %s" % ("format", "cases", "info ok", "failed", "findings",
                                       "seeds"))
    for f in formats:
        rs = [r for r in results if r[0] == f]
        ok = sum(1 for r in rs if r[6] == 0)
        bad = sum(1 for r in rs if r[5])
        print("%-8s %6d %7d %7d %8d  %s" % (f, len(rs), ok, len(rs) - ok, bad,
                                            ", ".join(s.name for s in seeds[f])))
    by_kind = {}
    for f, i, s, kind, desc, failures, rc in results:
        for fk, msg in failures:
            by_kind.setdefault(fk, []).append((f, i, s, kind, desc, msg))
    for fk, msg in extra:
        by_kind.setdefault(fk, []).append(("-", 0, None, "-", "-", msg))
    if by_kind:
        print("findings by kind:")
        for fk in sorted(by_kind, key=lambda k: -len(by_kind[k])):
            cs = by_kind[fk]
            print("  %-26s %4d  (%s)" % (fk, len(cs), ", ".join(
                "%s %d" % (f, sum(1 for c in cs if c[0] == f)) for f in formats
                if any(c[0] == f for c in cs))))
        for fk in sorted(by_kind, key=lambda k: -len(by_kind[k])):
            print("%s:" % fk)
            for f, i, s, kind, desc, msg in by_kind[fk][:a.show]:
                if s is None:
                    print("  %s" % msg)
                    continue
                print("  %s:%d seed %s, %s: %s" % (f, i, s.name, desc, msg[:240]))
                print("    replay: %s %s %s %s/replay --seed %d --only %s:%d --keep%s" % (
                    sys.executable, sys.argv[0], fvr, scratch, a.seed, f, i,
                    " --data " + a.data if a.data else ""))
                print("    (the case's files: %s/replay/jobs/%s/%d)" % (scratch, f.replace(".", "_"), i))
        print("mutate_cli: FAILED, %d findings" % sum(len(v) for v in by_kind.values()))
        return 1
    print("mutate_cli: passed")
    return 0


if __name__ == "__main__":
    sys.exit(main())
