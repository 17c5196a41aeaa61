"""The world process: the Zenoh runtime around the model library (``shoal.world``).

The model knows nothing of the network; this package runs it as a peer. :mod:`.process` is the
cycle loop (:class:`~shoal.world.runtime.process.WorldProcess`) and :mod:`.cli` the ``shoal
world`` command; each collaborator is passed in explicitly: :mod:`.engine` (the model as the
runtime sees it), :mod:`.clock` (realtime pacing, the lockstep gate), :mod:`.lockstep` (the act
channel the loop drains), :mod:`.ingress` (act decoding and validation, error replies),
:mod:`.roster` (slots, joins, deaths), :mod:`.publish` (declared publishers, events),
:mod:`.queries` (the queryables), :mod:`.ctl` and :mod:`.params` (``world/ctl`` and settable
parameters) and :mod:`.ctlclient` (``shoal ctl``).
"""
