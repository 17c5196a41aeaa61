"""Every committed vector decodes, re-encodes byte for byte, and every must-fail case fails."""

import json
import shutil
from pathlib import Path

import pytest

from shoal.errors import ProtocolError
from shoal.protocol import decode, encode
from shoal.protocol import vectors_gen as gen

VECTOR_DIR = Path(gen.__file__).resolve().parent / "vectors"
RECORDS = [r for p in sorted(VECTOR_DIR.glob("*.json")) for r in json.loads(p.read_text())]
VALID = [r for r in RECORDS if not r.get("must_fail")]
FAILING = [r for r in RECORDS if r.get("must_fail")]


def test_vectors_exist_for_every_kind():
    from shoal.protocol import KINDS

    assert {r["kind"] for r in VALID} == set(KINDS)
    assert len(FAILING) >= 30


@pytest.mark.parametrize("record", VALID, ids=[r["name"] for r in VALID])
def test_valid_vector_round_trips_byte_for_byte(record):
    data = bytes.fromhex(record["hex"])
    decoded = decode(record["kind"], data)
    assert gen.to_json(decoded) == record["message"]
    canonical = bytes.fromhex(record.get("canonical_hex", record["hex"]))
    assert encode(record["kind"], decoded) == canonical
    assert encode(record["kind"], gen.from_json(record["message"])) == canonical


@pytest.mark.parametrize("record", FAILING, ids=[r["name"] for r in FAILING])
def test_must_fail_vector_is_rejected_with_its_reason(record):
    with pytest.raises(ProtocolError) as err:
        decode(record["kind"], bytes.fromhex(record["hex"]))
    assert record["reason"] in str(err.value)


def test_check_passes_on_committed_vectors(capsys):
    assert gen.main(["--check", "--dir", str(VECTOR_DIR)]) == 0


def test_check_fails_and_names_an_altered_vector(tmp_path, capsys):
    copy = tmp_path / "vectors"
    shutil.copytree(VECTOR_DIR, copy)
    path = copy / "act.json"
    records = json.loads(path.read_text())
    records[0]["hex"] = records[0]["hex"][:-2] + "00"
    path.write_text(json.dumps(records, indent=1) + "\n")
    assert gen.main(["--check", "--dir", str(copy)]) == 1
    out = capsys.readouterr().out
    assert "act.json: act_full: stale (hex differ)" in out


def test_check_fails_on_a_missing_file_and_write_repairs_it(tmp_path, capsys):
    copy = tmp_path / "vectors"
    shutil.copytree(VECTOR_DIR, copy)
    (copy / "sense.json").unlink()
    assert gen.main(["--check", "--dir", str(copy)]) == 1
    assert "sense.json: missing" in capsys.readouterr().out
    assert gen.main(["--dir", str(copy)]) == 0
    assert gen.main(["--check", "--dir", str(copy)]) == 0
