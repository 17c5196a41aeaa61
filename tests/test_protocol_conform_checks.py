"""The conformance checker's pass/fail rules, without a network."""

from shoal.protocol import decode, decode_act, encode
from shoal.protocol.conform_checks import SENSOR_SUITE, ActLog, Report, synthetic_sensors


def act(agent_id, tick, **fields):
    return encode("act", {"id": agent_id, "tick": tick, **fields})


def test_synthetic_sensors_conform_to_the_sense_schema():
    for tick in range(8):
        msg = {"id": 0, "tick": tick, "time": 0.0, "sensors": synthetic_sensors(SENSOR_SUITE,
                                                                                 tick)}
        decoded = decode("sense", encode("sense", msg))
        assert "conformance_unknown_sensor" in decoded["sensors"]
        assert len(decoded["sensors"]["signal_id"]) == len(decoded["sensors"]["signal_dir"])


def test_a_clean_log_passes():
    log = ActLog(2)
    for t in range(4):
        log.add("shoal/s/act/2", act(2, t, thrust=[0.5, 0.0, 0.0]), t, decode_act)
    report = Report()
    log.report(report, 4)
    assert report.passed, report.render()


def test_each_defect_fails_its_own_check():
    log = ActLog(2)
    log.add("shoal/s/act/2", b"\xc1", 0, decode_act)
    log.add("shoal/s/act/3", act(3, 0), 0, decode_act)
    log.add("shoal/s/act/2", act(5, 0), 0, decode_act)
    log.add("shoal/s/act/2", act(2, 7), 0, decode_act)
    log.add("shoal/s/act/2", act(2, 0, fins=[2.0, 0.0]), 0, decode_act)
    report = Report()
    log.report(report, 2)
    status = {name: s for s, name, _ in report.checks}
    assert status["act: every payload decodes per SPEC (act)"] == "FAIL"
    assert status["act: put on act/2, the assigned id"] == "FAIL"
    assert status["act: the id field equals the key's id"] == "FAIL"
    assert status["act: tick is the tick of the sense it answers"] == "FAIL"
    assert status["act: one arrives for every sense tick"] == "FAIL"  # tick 1 missing
    assert status["act: thrust, fins and sonar_steer within [-1, 1]"] == "WARN"
    assert not report.passed
    assert "DOES NOT CONFORM" in report.render()


def test_duplicates_and_early_acts_only_warn():
    log = ActLog(0)
    log.add("shoal/s/act/0", act(0, 0), None, decode_act)
    for _ in range(2):
        log.add("shoal/s/act/0", act(0, 0), 0, decode_act)
    report = Report()
    log.report(report, 1)
    assert report.passed and report.counts()["WARN"] == 2
