"""The global path layer (README "Path layer"): a shortest collision-free path around the static
obstacles inside the arena, replanning and stall detection, for the MPC's myopic horizon.

Modules (import the one you need; this package file loads nothing, so plain-data users of
``settings`` do not pay for networkx):

- ``geometry``: circles, line and arc pieces, ``PlannedPath`` (arc length, projection, clearance);
- ``visibility``: the tangent visibility-graph planner (``plan_path``, ``PathPlanner``);
- ``settings``: ``PathLayerSettings`` (every tunable with unit and default);
- ``layer``: ``PathLayer``, the stateful object a node or a simulation loop steps.
"""
