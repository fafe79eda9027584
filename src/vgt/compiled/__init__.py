"""Compiled kernels (numba) of the hot paths of the physical planner: being retired.

The one compiled source of the model is now :mod:`vgt.kernels` (Cython,
compiled when the package is installed), which :mod:`vgt.module`,
:mod:`vgt.chain` and :mod:`vgt.truss` wrap. The numba kernels here are copies
of its kinematics (``kinematics``, ``chain_point``) that the numba SQP
kernels (``sqp_terms``, ``polish``, ...) still call from inside numba; they
are being ported to ``vgt.kernels`` slice by slice and removed. Until then
each is tested against the compiled kernels and the numpy oracles in
``tests/support``.

They compute, for one configuration at a time, in loops that numba compiles
to machine code, what an SQP iteration of the physical planner evaluates many
times. Importing this package imports numba (about 0.5 s); nothing in
``import vgt`` does. Kernels are compiled on first use and cached on disk
(``cache=True``), so the compile cost is paid once per machine.
"""
