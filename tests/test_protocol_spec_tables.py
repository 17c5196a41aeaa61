"""protocol/SPEC.md and protocol/schema.py describe the same messages (names, order, required)."""

import re
from pathlib import Path

import pytest

from shoal.protocol.schema import SENSOR_FIELDS, SPECS

SPEC = (Path(__file__).resolve().parents[1] / "protocol" / "SPEC.md").read_text()
SECTIONS = re.split(r"^### ", SPEC, flags=re.M)


def tables(section):
    """Rows of each markdown table in a section, as lists of cells."""
    out, current = [], None
    for line in section.splitlines():
        if line.startswith("|"):
            cells = [c.strip() for c in re.split(r"(?<!\\)\|", line.strip().strip("|"))]
            if current is None:
                current = [cells]
                out.append(current)
            elif not set(line) <= set("|- "):
                current.append(cells)
        else:
            current = None
    return out


def message_tables():
    found = {}
    for section in SECTIONS:
        heading = section.splitlines()[0] if section else ""
        names = re.findall(r"`(\w+)`", heading.split("—")[0])
        fields = [t for t in tables(section) if t[0][:3] == ["field", "type", "req"]]
        for name, table in zip(names, fields, strict=False):
            found[name] = table[1:]
    return found


TABLES = message_tables()


def test_every_message_kind_has_a_table():
    assert set(TABLES) == set(SPECS)


@pytest.mark.parametrize("kind", sorted(SPECS))
def test_fields_order_and_required_match(kind):
    rows = TABLES[kind]
    spec_fields = [(f"`{f.name}`", "req" if f.required else "") for f in SPECS[kind].fields]
    doc_fields = [(r[0], "req" if r[2] == "req" else "") for r in rows]
    assert doc_fields == spec_fields


def test_sensor_key_table_matches_the_codec():
    section = next(s for s in SECTIONS if s.startswith("4.3"))
    table = next(t for t in tables(section) if t[0][:2] == ["key", "type"])
    assert [r[0].strip("`") for r in table[1:]] == list(SENSOR_FIELDS)


def test_key_table_max_sizes_match():
    section = next(s for s in re.split(r"^## ", SPEC, flags=re.M) if s.startswith("3."))
    table = next(t for t in tables(section) if t[0][0].startswith("key"))
    units = {"KiB": 1024, "MiB": 1024 * 1024}
    checked = set()
    for row in table[1:]:
        kinds = re.findall(r"`(\w+)`", row[3])
        sizes = [int(n) * units[u] for n, u in re.findall(r"(\d+) (KiB|MiB)", row[4])]
        for kind, size in zip(kinds, sizes, strict=True):
            assert SPECS[kind].max_size == size, (kind, row)
            checked.add(kind)
    assert checked == set(SPECS)
