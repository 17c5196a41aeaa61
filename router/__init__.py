"""The router: carries inter-agent frames and degrades them by an acoustic or optical channel.

Pure channel models (no networking): :mod:`~shoal.router.acoustic` (delay, Thorp absorption,
transmission loss, Urick/Wenz noise, SNR), :mod:`~shoal.router.detection` (Eb/N0, BER by
modulation, Rician fading, packet error), :mod:`~shoal.router.optical` (Beer–Lambert, beam
spreading), :mod:`~shoal.router.los` (vectorised line of sight over the heightfield),
:mod:`~shoal.router.keyed` (counter-based draws keyed by seed, sender, receiver, frame),
:mod:`~shoal.router.sound` (travel times, fixed or gsw profile), :mod:`~shoal.router.links`
(batch link evaluation), :mod:`~shoal.router.schedule` (frames in flight: interference,
half-duplex, delivery at the simulated time), :mod:`~shoal.router.config` (the scenario's
``[channel]`` table). :mod:`~shoal.router.process` is the ``shoal router`` Zenoh process.
See docs/router.md.
"""
