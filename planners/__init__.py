"""Rolling planners for manipulation by rolling (plain numpy/scipy; no Drake diagram needed).

``rolling_planner.plan_rolling`` plans among obstacles by one of two methods
(``planner.method``): the paper's local-local planner (``local``, ``loops``) along a
collision-free configuration path (``sampling``), or short pieces solved directly
(``direct``, ``optimization``); ``straight`` finds the one straight roll that sets an
object's tilt (a closed-loop correction's shortest plan).  ``obstacles`` and ``convex`` check
poses; ``scenario`` is the planning scenario's schema; ``length_bound`` bounds from below how
far a spheroid under a ceiling must roll.
"""
