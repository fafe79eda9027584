"""The physically valid planner: real stroke, every member clear of every obstacle.

- :mod:`.problem` -- :class:`~.problem.PhysicalProblem`, posed in actuator space;
- :mod:`.structured` -- :func:`~.structured.solve_default`, what ``vgt.plan(scene, target)``
  runs: the proofs, then the structured SQP (:mod:`.structured_sqp` on the
  O(n) chain model :mod:`.compiled_model`) or, with ``solver="slsqp"``, the
  SLSQP planner;
- :mod:`.planner` -- :class:`~.planner.SLSQPPlanner`, the SLSQP planner (one method
  per strategy);
- :mod:`.enclosure` -- proof that obstacles enclose a target (flood fill);
- :mod:`.solve` -- one SLSQP solve (screened clearance rows, tip polish);
- :mod:`.bounds` -- proofs without a search (maximum reach, blocked target);
- :mod:`.check` -- the from-scratch verification of a configuration;
- :mod:`.result` -- :class:`PhysicalPlanResult`.

Submodules are imported on use; plan with :func:`vgt.plan` (options
:class:`vgt.planning.DefaultOptions`).
"""
