"""Builds fvr._fvr with the project's CMake for `pip install ./python`.

The C++ library and the module are one CMake build of the repository (the folder above this
one); only the target _fvr is built. FVR_CMAKE_ARGS adds configure options (e.g.
"-DFVR_WITH_CUDA=ON"); FVR_BUILD_DIR reuses an existing build folder instead of a fresh one.
"""
import os
import pathlib
import re
import shlex
import shutil
import subprocess
import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

HERE = pathlib.Path(__file__).resolve().parent
SOURCE = HERE.parent


def version():
    text = (SOURCE / "CMakeLists.txt").read_text()
    return re.search(r"project\(fvr VERSION ([0-9.]+)", text).group(1)


class CMakeBuild(build_ext):
    def build_extension(self, ext):
        given = os.environ.get("FVR_BUILD_DIR")
        build = pathlib.Path(given).resolve() if given else pathlib.Path(self.build_temp).resolve() / "cmake"
        if not (build / "CMakeCache.txt").exists():
            args = ["cmake", "-S", str(SOURCE), "-B", str(build), "-DCMAKE_BUILD_TYPE=Release",
                    "-DFVR_BUILD_PYTHON=ON", "-DFVR_BUILD_TESTS=OFF", "-DFVR_BUILD_BENCH=OFF",
                    f"-DPython3_EXECUTABLE={sys.executable}"]
            if shutil.which("ninja"):
                args += ["-G", "Ninja"]
            args += shlex.split(os.environ.get("FVR_CMAKE_ARGS", ""))
            subprocess.check_call(args)
        jobs = os.environ.get("CMAKE_BUILD_PARALLEL_LEVEL", str(os.cpu_count() or 1))
        subprocess.check_call(["cmake", "--build", str(build), "--target", "_fvr", "-j", jobs])
        built = sorted((build / "python" / "fvr").glob("_fvr*.so"))
        if not built:
            raise RuntimeError(f"the build in {build} made no fvr/_fvr module")
        target = pathlib.Path(self.get_ext_fullpath(ext.name))
        target.parent.mkdir(parents=True, exist_ok=True)
        shutil.copy(built[-1], target)


setup(version=version(), ext_modules=[Extension("fvr._fvr", sources=[])],
      cmdclass={"build_ext": CMakeBuild})
