"""Studies: many runs of one scenario over a grid of values (``shoal sweep``, docs/studies.md).

A study sits above runs, never inside the world: its design (:mod:`.design`) expands into runs
with derived seeds, an executor (:mod:`.executor`) hands them to an engine (:mod:`.engines`:
a real ``shoal run`` on the bus, or :mod:`.inprocess`), each run writes its own run folder, the
study folder (:mod:`.store`) records what finished, and :mod:`.results` collates one table.
"""
