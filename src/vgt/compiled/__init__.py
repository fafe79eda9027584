"""Compiled kernels (numba) of the hot paths of the physical planner.

The numpy functions of :mod:`vgt.module`, :mod:`vgt.chain`, :mod:`vgt.truss`
and :mod:`vgt.distance` stay the library's reference implementation: they are
batched, documented and used everywhere else. The kernels here compute the
same quantities for one configuration at a time, in loops that numba compiles
to machine code, because an SQP iteration of the physical planner evaluates
one configuration many times and numpy's per-call overhead, not arithmetic,
was its cost. Every kernel is tested against its numpy counterpart.

Importing this package imports numba (about 0.5 s); nothing in ``import vgt``
does. Kernels are compiled on first use and cached on disk (``cache=True``),
so the compile cost is paid once per machine.
"""
