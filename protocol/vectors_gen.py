"""Generate (or check) the language-neutral test vectors in ``protocol/vectors/<kind>.json``.

    python -m shoal.protocol.vectors_gen            # write the vectors
    python -m shoal.protocol.vectors_gen --check    # exit 1, listing stale vectors, if any differ

A record is ``{"name", "kind", "message", "hex"}`` (``message`` in JSON form: a ``bin`` is
``{"$bin": "<hex>"}``), optionally ``canonical_hex`` when the wire form has extra or reordered
keys, or ``{"name", "kind", "must_fail": true, "hex", "reason"}``. Generating checks every case
against this codec first, so a vector that the codec itself would not pass is never written.
"""

from __future__ import annotations

import argparse
import json
import sys
from collections.abc import Iterable
from pathlib import Path
from typing import Any

import msgpack

from shoal.errors import ProtocolError
from shoal.protocol.codec import decode, encode
from shoal.protocol.vectors_cases import MUST_FAIL, VALID

DEFAULT_DIR = Path(__file__).resolve().parent / "vectors"


def to_json(value: Any) -> Any:
    """The JSON form of a decoded message: ``bytes`` become ``{"$bin": hex}``."""
    if isinstance(value, bytes):
        return {"$bin": value.hex()}
    if isinstance(value, dict):
        return {k: to_json(v) for k, v in value.items()}
    if isinstance(value, (list, tuple)):
        return [to_json(v) for v in value]
    return value


def from_json(value: Any) -> Any:
    """Inverse of :func:`to_json`."""
    if isinstance(value, dict):
        if set(value) == {"$bin"}:
            return bytes.fromhex(value["$bin"])
        return {k: from_json(v) for k, v in value.items()}
    if isinstance(value, list):
        return [from_json(v) for v in value]
    return value


def build_records() -> dict[str, list[dict[str, Any]]]:
    """Every vector record, grouped by message kind (file name), in case order."""
    files: dict[str, list[dict[str, Any]]] = {}
    for case in VALID:
        data = encode(case.kind, case.message)
        record: dict[str, Any] = {"name": case.name, "kind": case.kind,
                                  "message": to_json(case.message)}
        if case.wire is not None:
            wire = msgpack.packb(case.wire, use_bin_type=True)
            if encode(case.kind, decode(case.kind, wire)) != data:
                raise AssertionError(f"{case.name}: the wire form does not canonicalise")
            record["hex"] = wire.hex()
            record["canonical_hex"] = data.hex()
        else:
            if decode(case.kind, data) != case.message:
                raise AssertionError(f"{case.name}: decode(encode(message)) != message")
            record["hex"] = data.hex()
        files.setdefault(case.kind, []).append(record)
    for bad in MUST_FAIL:
        try:
            decode(bad.kind, bad.payload)
        except ProtocolError as exc:
            if bad.reason not in str(exc):
                raise AssertionError(f"{bad.name}: reason {exc} lacks {bad.reason!r}") from None
        else:
            raise AssertionError(f"{bad.name}: decoded although it must fail")
        files.setdefault(bad.kind, []).append({"name": bad.name, "kind": bad.kind,
                                               "must_fail": True, "hex": bad.payload.hex(),
                                               "reason": bad.reason})
    return files


def render(records: list[dict[str, Any]]) -> str:
    """The exact text of one vector file."""
    return json.dumps(records, indent=1, ensure_ascii=False) + "\n"


def write(folder: Path) -> list[Path]:
    """Write every vector file into ``folder``; return the files written."""
    folder.mkdir(parents=True, exist_ok=True)
    written = []
    for kind, records in build_records().items():
        path = folder / f"{kind}.json"
        path.write_text(render(records), encoding="utf-8")
        written.append(path)
    return written


def stale(folder: Path) -> list[str]:
    """Descriptions of every vector in ``folder`` that differs from what would be generated."""
    problems: list[str] = []
    wanted = build_records()
    for kind, records in wanted.items():
        path = folder / f"{kind}.json"
        if not path.is_file():
            problems.append(f"{path.name}: missing")
            continue
        try:
            on_disk = json.loads(path.read_text(encoding="utf-8"))
        except json.JSONDecodeError as exc:
            problems.append(f"{path.name}: not valid JSON ({exc})")
            continue
        problems.extend(_compare(path.name, records, on_disk))
        if not problems and path.read_text(encoding="utf-8") != render(records):
            problems.append(f"{path.name}: formatting differs (regenerate)")
    for path in sorted(folder.glob("*.json")):
        if path.stem not in wanted:
            problems.append(f"{path.name}: no such message kind is generated")
    return problems


def _compare(file: str, wanted: list[dict[str, Any]], got: Iterable[Any]) -> list[str]:
    by_name = {r.get("name"): r for r in got if isinstance(r, dict)}
    out = []
    for record in wanted:
        have = by_name.pop(record["name"], None)
        if have is None:
            out.append(f"{file}: {record['name']}: missing")
        elif have != record:
            diff = sorted(k for k in set(record) | set(have) if record.get(k) != have.get(k))
            out.append(f"{file}: {record['name']}: stale ({', '.join(diff)} differ)")
    out.extend(f"{file}: {name}: not generated any more" for name in by_name)
    return out


def main(argv: list[str] | None = None) -> int:
    parser = argparse.ArgumentParser(prog="python -m shoal.protocol.vectors_gen",
                                     description=__doc__.splitlines()[0])
    parser.add_argument("--check", action="store_true",
                        help="do not write; exit 1 listing vectors that are stale")
    parser.add_argument("--dir", type=Path, default=DEFAULT_DIR,
                        help=f"vector folder (default {DEFAULT_DIR})")
    args = parser.parse_args(argv)
    if args.check:
        problems = stale(args.dir)
        for line in problems:
            print(f"stale: {line}")
        if problems:
            print(f"{len(problems)} stale vector(s); run python -m shoal.protocol.vectors_gen")
            return 1
        print(f"vectors in {args.dir} are up to date")
        return 0
    for path in write(args.dir):
        print(f"wrote {path}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
