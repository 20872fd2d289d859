"""USD export of terrains and rollouts (usd-core / ``pxr``), so a run can be inspected in usdview, Omniverse, Blender.

Modules: ``stage`` (stage setup, output-path checks, atomic save, validation), ``terrain_usd`` (terrain mesh,
sub-terrain prims, waypoints), ``rollout_usd`` (simulate with an action source and author the robots' links and
depth cameras as time samples), ``sources`` (the action-source registry), ``render`` (headless matplotlib picture of
an exported stage). The CLI is ``python -m xp_engine.export_usd``.

Only ``stage``, ``terrain_usd``, ``rollout_usd`` and ``render`` import ``pxr``; this package file and ``sources``
do not, so training code can register an action source without usd-core.
"""
