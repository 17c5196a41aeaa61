"""A blue-green LED modem: a frame arrives when the receiver is in view and within range."""

import numpy as np

from shoal.router import links
from shoal.router.media import Medium, check


class LedConfig:
    interference = False  # a beam is not summed with other senders' light

    def __init__(self, table, where):
        check.known_keys(table, {"range_m", "bit_rate", "max_frame_bytes"}, where)
        self.range_m = check.number(table, "range_m", 10.0, where, low=0.0)
        self.bit_rate = check.number(table, "bit_rate", 1e5, where, low=1.0)
        self.max_frame_bytes = check.integer(table, "max_frame_bytes", 1024, where, low=1)
        self.overhead_bits, self.half_duplex = 16, True


def evaluate(cfg, around, batch):
    margin = np.where(batch.distance_m <= cfg.range_m, 10.0, -10.0)  # dB over the receiver's need
    return batch.receptions(clear=batch.line_of_sight(around.los), level_db=margin,
                            snr_db=margin, delay_s=batch.distance_m / 2.25e8,
                            bit_rate=cfg.bit_rate)


def decide(cfg, rec, interference):
    outcome = np.where(rec.snr_db > 0, links.DELIVERED, links.BELOW_THRESHOLD)
    outcome = np.where(rec.clear, outcome, links.NO_LINE_OF_SIGHT)
    return outcome.astype(np.int8), rec.snr_db


MEDIUM = Medium(parse=LedConfig, evaluate=evaluate, decide=decide)
