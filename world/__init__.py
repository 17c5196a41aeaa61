"""The world model (terrain, water, bodies, collision, contaminants, sensors) and its process.

A frozen :class:`~shoal.world.model.Model` holds what is constant for a run; a
:class:`~shoal.world.state.State` holds what changes each tick; ``shoal.world.step.step`` is the
pure ``step(model, state, actions, rng) -> state``. The model has no networking: the
Zenoh runtime, ``shoal.world.runtime``, wraps it, and no model module imports the runtime.
"""
