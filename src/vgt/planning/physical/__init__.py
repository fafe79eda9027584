"""The physically valid planner: real stroke, every member clear of every obstacle.

- :mod:`.problem` -- :class:`~.problem.PhysicalProblem`, posed in actuator space;
- :mod:`.planner` -- :class:`PhysicalPlanner` (one method per strategy) and
  :func:`plan_physical` (alias ``plan_default``);
- :mod:`.structured` -- :func:`plan_structured`, what ``vgt.plan(scene, target)``
  runs: the proofs, then the structured SQP (:mod:`.structured_sqp` on the
  O(n) chain model :mod:`.chain_model`) for long chains and the SLSQP
  planner for short ones (option ``solver``);
- :mod:`.enclosure` -- proof that obstacles enclose a target (flood fill);
- :mod:`.solve` -- one SLSQP solve (screened clearance rows, tip polish);
- :mod:`.bounds` -- proofs without a search (maximum reach, blocked target);
- :mod:`.check` -- the from-scratch verification of a configuration;
- :mod:`.result` -- :class:`PhysicalPlanResult`.

Submodules are imported on use; import names from :mod:`vgt.planning`.
"""
