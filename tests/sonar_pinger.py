"""A behaviour that uses the sonar as an actuator: it pings every third tick (tests only).

Between pings the sonar says "no reading" (``max_range`` on every beam); the fan is swept left
and right by its full yaw, as agents/rust/shoal-agent/examples/pinger.rs does.
"""

from shoal.agents.behaviour import Action, Behaviour

EVERY = 3


class Pinger(Behaviour):
    def setup(self, info):
        self.max_range = info.kind_params.get("sonar_max_range", 50.0)
        self.ahead = None
        self.seen = []  # (tick, sonar) of every reading, for the tests

    def act(self, reading):
        self.seen.append((reading.tick, reading.get("sonar")))
        if reading.tick % EVERY == 1:  # the sense after a ping carries its echo
            self.ahead = reading.get("sonar", [self.max_range])[0]
        sweep = 1.0 if reading.tick % (2 * EVERY) == 0 else -1.0
        return Action(thrust=(0.3, 0.0, 0.0), sonar_ping=reading.tick % EVERY == 0,
                      sonar_steer=(sweep, 0.0))
