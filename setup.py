"""Build of the compiled kernels (``vgt.kernels``); everything else is in pyproject.toml."""

from Cython.Build import cythonize
from setuptools import Extension, setup

# -O2 and no -march=native: a wheel built here must run on other CPUs
KERNELS = [
    "kinematics", "paper", "distance", "check", "riccati", "chain_terms", "clearance",
    "chain_point", "dual_qp", "sqp_terms", "polish", "lifted", "self_clearance", "servo",
    "motion", "detour",
]  # fmt: skip
extensions = [
    Extension(f"vgt.kernels.{name}", [f"src/vgt/kernels/{name}.pyx"], extra_compile_args=["-O2"])
    for name in KERNELS
]

setup(
    ext_modules=cythonize(
        extensions,
        compiler_directives={
            "language_level": 3,
            "boundscheck": False,
            "wraparound": False,
            "cdivision": True,
        },
    ),
)
