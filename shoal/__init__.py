"""shoal: a simulation framework for self-organising swarms of underwater robots and sensor nodes.

The installed namespace maps the repository's folders: ``shoal.world`` (``world/``),
``shoal.router`` (``router/``), ``shoal.agents`` (``agents/python/``), ``shoal.analyzer``
(``analyzer/``), ``shoal.scenarios`` (``scenarios/``) and ``shoal.protocol`` (``protocol/``).
"""

__version__ = "0.1.0"
