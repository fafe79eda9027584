"""The paper's method (Yang, Jiang & Hu 2015): problem (17) and its solvers.

- :mod:`.problem` -- :class:`PaperProblem`, problem (17) with its derivatives;
- :mod:`.closed_form` -- the explicit optimum without active obstacles;
- :mod:`.sqp` -- Algorithm 1 (:func:`solve_paper_sqp`);
- :mod:`.fast` -- the structured solver (:func:`solve_paper_fast`), with its
  banded interior-point method in :mod:`.ipm`;
- :mod:`.batch` -- many targets in one call (:func:`plan_paper_batch`);
- :mod:`.data` -- the paper's data and constants, and reference instances.

Submodules are imported on use; import names from :mod:`vgt.planning`.
"""
