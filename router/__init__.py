"""The router: carries inter-agent frames and degrades them by an acoustic or optical channel.

Pure channel models (no networking): the media of :mod:`~shoal.router.media`, one plugin
module each with its configuration, link evaluation and decision —
:mod:`~shoal.router.media.acoustic` (delay, Thorp absorption, transmission loss, Urick/Wenz
noise, SNR) and :mod:`~shoal.router.media.optical` (Beer–Lambert, beam spreading);
:mod:`~shoal.router.detection` (Eb/N0, BER by modulation, Rician fading, packet error),
:mod:`~shoal.router.los` (line of sight over the heightfield, by the kernels of
:mod:`shoal.world.terrain.geometry`), :mod:`~shoal.router.keyed` (counter-based draws keyed
by seed, sender, receiver, frame), :mod:`~shoal.router.sound` (travel times, fixed or gsw profile),
:mod:`~shoal.router.links` (what every medium's receptions share), :mod:`~shoal.router.intervals`
(pairwise interval sums), :mod:`~shoal.router.timeline` (interference by prefix sums),
:mod:`~shoal.router.openqueue` (the receptions still to decide) and
:mod:`~shoal.router.schedule` (frames in flight: modem queues, interference, half-duplex),
:mod:`~shoal.router.parallel` (the heavy passes on threads),
:mod:`~shoal.router.corrupt` (bit flips), :mod:`~shoal.router.tally` (counts per link),
:mod:`~shoal.router.config` (the scenario's ``[channel]`` table). :mod:`~shoal.router.core`
is the message logic and :mod:`~shoal.router.process` the ``shoal router`` Zenoh process.
See docs/router.md.
"""
