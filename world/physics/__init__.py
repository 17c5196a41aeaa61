"""Bodies' physics, one concern per module, all over the N agents at once.

``dynamics`` (the integrator: fins, buoyancy, thrust and its power, drag, speed cap, as one
compiled pass of ``kernel``), ``bounds`` (speed cap, sea surface, world edges, moorings),
``energy`` (battery drain and docking), ``narrowing`` (which sweeps can reach the seabed) and
``collision`` (sphere versus seabed mesh). ``shoal.world.step`` runs them in a fixed order;
``testing`` builds small models for tests and benchmarks.
"""
