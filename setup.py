"""Build the compiled core `regrasp._lazyprm` against the Coal headers and library that
the `coal`/`libcoal` wheels ship (cmeel prefix), with Eigen from `cmeel-eigen`.

At run time the extension finds `libcoal.so` through an rpath relative to itself
(`$ORIGIN/../cmeel.prefix/lib` for a normal install) and through the copy that
`import coal` has already loaded (regrasp imports coal first).
"""

from __future__ import annotations

import os
import sys
import sysconfig
from pathlib import Path

import numpy as np
from Cython.Build import cythonize
from setuptools import Extension, setup


def _has_headers(prefix: Path) -> bool:
    return (prefix / "include" / "coal" / "collision.h").is_file() and \
        (prefix / "include" / "eigen3" / "Eigen" / "Dense").is_file()


def _cmeel_prefix() -> Path:
    """The cmeel prefix holding both Coal's and Eigen's headers.

    Searched along sys.path in order, so pip's isolated build environment (which has the
    build requirements coal and cmeel-eigen) wins over a target environment that has
    coal installed but not cmeel-eigen.
    """
    candidates = [Path(entry) / "cmeel.prefix" for entry in sys.path if entry]
    for key in ("purelib", "platlib"):
        candidates.append(Path(sysconfig.get_paths()[key]) / "cmeel.prefix")
    try:
        import cmeel  # noqa: PLC0415

        candidates.append(Path(cmeel.__file__).resolve().parent.parent / "cmeel.prefix")
    except ImportError:
        pass
    for c in candidates:
        if _has_headers(c):
            return c
    raise RuntimeError(
        "Coal and Eigen headers not found in one cmeel prefix: install the build requirements "
        f"(pip install coal cmeel-eigen) or build with build isolation; looked in {[str(c) for c in candidates]}"
    )


prefix = _cmeel_prefix()
include = prefix / "include"
eigen = include / "eigen3"
if not (eigen / "Eigen" / "Dense").is_file():
    raise RuntimeError(f"Eigen headers not found under {eigen}: pip install cmeel-eigen")

extra_compile = ["-O3", "-std=c++17", "-DNDEBUG", "-Wno-unused-function", "-Wno-deprecated-declarations"]
if os.environ.get("REGRASP_NATIVE") == "1":
    extra_compile.append("-march=native")

ext = Extension(
    "regrasp._lazyprm",
    sources=["src/regrasp/_lazyprm.pyx"],
    # the core's headers: a change to one rebuilds the extension (not only a .pyx change)
    depends=sorted(str(p) for p in Path("src/regrasp/_core").glob("*.hpp")),
    include_dirs=[np.get_include(), str(include), str(eigen), "src/regrasp"],
    library_dirs=[str(prefix / "lib")],
    libraries=["coal"],
    runtime_library_dirs=["$ORIGIN/../cmeel.prefix/lib", str(prefix / "lib")],
    extra_compile_args=extra_compile,
    define_macros=[("NPY_NO_DEPRECATED_API", "NPY_1_7_API_VERSION")],
    language="c++",
)

setup(ext_modules=cythonize([ext], compiler_directives={"language_level": "3"}))
