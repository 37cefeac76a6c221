"""Builds the extension cannula._cannula with CMake (the project's own
build, python/CMakeLists.txt) for pip: see pyproject.toml and docs/python.md.

Environment: CANNULA_CMAKE_BUILD_DIR, the CMake build folder to use (default
build-pip in the source tree; an existing folder, `build` say, is reused as
it is, when it builds for the same interpreter);
CANNULA_CMAKE_ARGS, extra arguments to CMake's configure step.
"""

import os
import pathlib
import shlex
import subprocess
import sys

from setuptools import Extension, setup
from setuptools.command.build_ext import build_ext

TOP = pathlib.Path(__file__).resolve().parent


class CMakeExtension(Extension):
    def __init__(self, name):
        super().__init__(name, sources=[])


class CMakeBuild(build_ext):
    @staticmethod
    def _cached_python(build):
        # the interpreter an existing build folder was configured for, or None
        cache = build / "CMakeCache.txt"
        if not cache.exists():
            return None
        for line in cache.read_text().splitlines():
            if line.startswith("Python_EXECUTABLE:"):
                return line.split("=", 1)[1]
        return sys.executable

    def build_extension(self, ext):
        build = pathlib.Path(os.environ.get("CANNULA_CMAKE_BUILD_DIR", TOP / "build-pip"))
        if not build.is_absolute():
            build = TOP / build
        configure = ["cmake", "-S", str(TOP), "-B", str(build), "-DCANNULA_BUILD_PYTHON=ON"]
        cached = self._cached_python(build)
        if cached is None:  # a new build folder: the module only, for this Python
            configure += ["-DCMAKE_BUILD_TYPE=Release", "-DCANNULA_BUILD_TESTS=OFF",
                          "-DCANNULA_BUILD_BENCHMARKS=OFF", f"-DPython_EXECUTABLE={sys.executable}"]
        elif os.path.realpath(cached) != os.path.realpath(sys.executable):
            # never retarget someone's build folder (its tests run that Python)
            raise RuntimeError(f"{build} builds for {cached}, not {sys.executable}: "
                               "set CANNULA_CMAKE_BUILD_DIR to another folder")
        configure += shlex.split(os.environ.get("CANNULA_CMAKE_ARGS", ""))
        subprocess.run(configure, check=True)
        jobs = str(os.cpu_count() or 1)
        subprocess.run(["cmake", "--build", str(build), "--target", "_cannula", "-j", jobs],
                       check=True)
        built = next((build / "python" / "cannula").glob("_cannula*.so"))
        target = pathlib.Path(self.get_ext_fullpath(ext.name))
        target.parent.mkdir(parents=True, exist_ok=True)
        self.copy_file(str(built), str(target))


# setuptools' own build folder beside CMake's, not in CMake's `build`.
setup(ext_modules=[CMakeExtension("cannula._cannula")], cmdclass={"build_ext": CMakeBuild},
      options={"build": {"build_base": "build-pip/setuptools"}})
