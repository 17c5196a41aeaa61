"""A Supporter that raises mid-run: a behaviour bug a study must survive (tests only)."""

from shoal.agents.supporter import Supporter


class FailsAfterAMoment(Supporter):
    def act(self, reading):
        if reading.time >= 0.2:
            raise RuntimeError(f"boom at t = {reading.time:.2f} s (agent {self.info.id})")
        return super().act(reading)
