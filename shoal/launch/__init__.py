"""``shoal run``: the launcher that starts a scenario's processes, watches them and reports.

:mod:`.cli` is the command line and :mod:`.options` the settings it hands over; both import
nothing heavy, so ``shoal run --help`` is quick. :mod:`.launcher` runs the scenario with its
parts: :mod:`.procs` (child processes), :mod:`.start` (the race-free start-up), :mod:`.progress`
(the display), :mod:`.faults` (``[[faults]]`` on time), :mod:`.summary` (the tally of a run) and
:mod:`.report` (the finish line and exit status).
"""
