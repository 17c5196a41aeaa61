"""The world model: terrain, water, bodies, collision, contaminants and sensors, with no networking.

A frozen :class:`~shoal.world.model.Model` holds what is constant for a run; a
:class:`~shoal.world.state.State` holds what changes each tick; ``shoal.world.step.step`` is the
pure ``step(model, state, actions, rng) -> state``. The Zenoh runtime wraps this library.
"""
