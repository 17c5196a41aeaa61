"""Bodies' physics, one concern per module, all vectorised over the N agents.

``buoyancy`` (gravity and buoyancy), ``drag`` (quadratic drag relative to the current),
``thrust`` (body-axis thrusters and their power), ``fins`` (turning), ``bounds`` (speed cap,
sea surface, world edges, moorings), ``energy`` (battery drain and docking), ``narrowing``
(which sweeps can reach the seabed), ``collision`` (sphere versus seabed mesh) and
``dynamics`` (the integrator). ``shoal.world.step`` runs them in a fixed order; ``testing``
builds small models for tests and benchmarks.
"""
