"""The physically valid planner: real stroke, every member clear of every obstacle.

- :mod:`.problem` -- :class:`PhysicalProblem`, posed in actuator space;
- :mod:`.planner` -- :class:`PhysicalPlanner` (one method per strategy) and
  :func:`plan_physical` (alias ``plan_default``);
- :mod:`.solve` -- one SLSQP solve (screened clearance rows, tip polish);
- :mod:`.bounds` -- proofs without a search (maximum reach, blocked target);
- :mod:`.check` -- the from-scratch verification of a configuration;
- :mod:`.result` -- :class:`PhysicalPlanResult`.

Submodules are imported on use; import names from :mod:`vgt.planning`.
"""
