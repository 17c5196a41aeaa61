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


def evaluate(cfg, around, tx, pos, alive):
    f, r, distance, common = links.common_fields(tx, pos, alive, around.seed_word)
    clear = links.line_of_sight_pairs(around.los, pos, common["src"], r)
    margin = np.where(distance <= cfg.range_m, 10.0, -10.0)  # dB over the receiver's need
    start = tx.start_s[f] + distance / 2.25e8
    return links.Receptions(clear=clear, level_db=margin, snr_db=margin, start_s=start,
                            end_s=start + tx.bits[f] / cfg.bit_rate, **common)


def decide(cfg, rec, interference):
    outcome = np.where(rec.snr_db > 0, links.DELIVERED, links.BELOW_THRESHOLD)
    outcome = np.where(rec.clear, outcome, links.NO_LINE_OF_SIGHT)
    return outcome.astype(np.int8), rec.snr_db


MEDIUM = Medium(parse=LedConfig, evaluate=evaluate, decide=decide)
