"""Build of the compiled kernels (``vgt.kernels``); everything else is in pyproject.toml."""

import os

from Cython.Build import cythonize
from setuptools import Extension, setup

# -O2 and no -march=native: a wheel built here must run on other CPUs; -g0: no debug
# information (Python's default -g doubles gcc's time on these large generated files)
KERNELS = [
    "kinematics", "paper", "distance", "check", "riccati", "chain_terms", "clearance",
    "chain_point", "dual_qp", "sqp_terms", "polish", "lifted", "self_clearance", "servo",
    "motion", "detour",
]  # fmt: skip
extensions = [
    Extension(
        f"vgt.kernels.{name}", [f"src/vgt/kernels/{name}.pyx"], extra_compile_args=["-O2", "-g0"]
    )
    for name in KERNELS
]

CORES = os.cpu_count() or 1

setup(
    ext_modules=cythonize(
        extensions,
        nthreads=CORES,
        compiler_directives={
            "language_level": 3,
            "boundscheck": False,
            "wraparound": False,
            "cdivision": True,
        },
    ),
    options={"build_ext": {"parallel": CORES}},  # the modules compiled side by side
)
