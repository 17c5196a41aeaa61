"""Write the built-in sensors' copies from their descriptions (``--check``: are they current?).

    python -m shoal.world.sensors.keys_gen [--check]

The protocol checks the built-in sensors' keys and wire types (SPEC §4.3) without importing the
world's numerical code, so it keeps a generated copy of them (``protocol/sense_keys.py``); and
docs/sensors.md shows each key's type, unit and meaning and each sensor's default noise between
``<!-- generated: ... -->`` markers. This writes both; ``--check`` (which the tests run) exits 1
when one is stale.
"""

from __future__ import annotations

import argparse
import sys
from pathlib import Path

from shoal.world.sensors.registry import builtin


def sense_keys_file() -> Path:
    from shoal.protocol import sense_keys

    return Path(sense_keys.__file__).resolve()


def sense_keys_source() -> str:
    """The text of ``protocol/sense_keys.py`` for the built-in sensors."""
    head = sense_keys_file().read_text().split("SENSORS:", 1)[0]
    lines = ["SENSORS: tuple[tuple[str, tuple[tuple[str, str], ...]], ...] = ("]
    for sensor in builtin():
        keys = [f'("{k.name}", "{k.wire}")' for k in sensor.keys]
        line = f'    ("{sensor.name}", ({", ".join(keys)},)),'
        if len(line) > 100:
            line = f'    ("{sensor.name}", (\n' + "".join(
                f"        {k},\n" for k in keys) + "    )),"
        lines.append(line)
    lines.append(")")
    return head + "\n".join(lines) + "\n"


MARK = "<!-- generated: {} (python -m shoal.world.sensors.keys_gen) -->"
END = "<!-- end of generated {} -->"


def docs_file() -> Path:
    return sense_keys_file().parents[1] / "docs" / "sensors.md"


def key_table() -> str:
    lines = ["| sensor | key | type | unit, frame | meaning |", "| --- | --- | --- | --- | --- |"]
    for s in builtin():
        for k in s.keys:
            wire = k.wire.replace("|", "\\|")
            lines.append(f"| {s.name} | `{k.name}` | {wire} | {k.unit} | {k.meaning} |")
    return "\n".join(lines)


def noise_table() -> str:
    lines = ["| sensor | sigma | bias | resolution | dropout | unit |",
             "| --- | --- | --- | --- | --- | --- |"]
    for s in builtin():
        if s.noise is not None:
            cells = [f"{getattr(s.noise, k):g}" if k in s.noise_keys else "—"
                     for k in ("sigma", "bias", "resolution", "dropout")]
            lines.append(f"| {s.name} | {' | '.join(cells)} | {s.summary or '—'} |")
    return "\n".join(lines)


def docs_source(text: str) -> str:
    """``text`` (docs/sensors.md) with its generated tables rewritten."""
    for name, table in (("sensor keys", key_table()), ("default noise", noise_table())):
        start, end = MARK.format(name), END.format(name)
        head, rest = text.split(start + "\n", 1)
        _, tail = rest.split(end, 1)
        text = f"{head}{start}\n{table}\n{end}{tail}"
    return text


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(description="Regenerate protocol/sense_keys.py and the "
                                     "tables of docs/sensors.md from the built-in sensors' "
                                     "descriptions.")
    parser.add_argument("--check", action="store_true",
                        help="only check: exit 1 when a file is stale")
    args = parser.parse_args(argv)
    outputs = [(sense_keys_file(), sense_keys_source())]
    if docs_file().exists():  # a source tree (an installed package has no docs/)
        outputs.append((docs_file(), docs_source(docs_file().read_text())))
    stale = [path for path, text in outputs if path.read_text() != text]
    for path, text in outputs:
        if args.check:
            print(f"{path}: {'stale' if path in stale else 'up to date'}")
        elif path in stale:
            path.write_text(text)
            print(f"wrote {path}")
    return 1 if args.check and stale else 0


if __name__ == "__main__":
    sys.exit(main())
