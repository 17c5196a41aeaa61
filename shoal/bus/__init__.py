"""The Zenoh side every shoal process shares: flags, sessions, threads, the world's token.

:mod:`.net` turns the networking options into a session configuration and opens sessions,
:mod:`.flags` adds the options to a command line; :mod:`.worldwatch` follows the world's
liveliness token (every other role exits when it goes); :mod:`.iothreads` tunes how Zenoh's own
threads share the cores with ours.
"""
