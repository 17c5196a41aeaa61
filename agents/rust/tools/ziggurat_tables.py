"""Write ``shoal-agent/src/rng/ziggurat.rs``: numpy's ziggurat tables for ``standard_normal``.

numpy's ``Generator.normal`` draws with a 256-layer ziggurat whose tables (``ki_double``,
``wi_double``, ``fi_double``) are constants in numpy's C sources; a Rust agent that must draw the
same numbers as a Python one (the Supporter's sphere variant) needs those exact doubles, written
as one row per layer.
They are read here from the static library numpy ships for Cython users
(``numpy/random/lib/libnpyrandom.a``, symbols in ``.rodata`` of ``distributions.c.o``), so no
value is retyped by hand. numpy is BSD-3-licensed; the tables are its work.

    .venv/bin/python agents/rust/tools/ziggurat_tables.py
"""

from __future__ import annotations

import struct
import subprocess
import sys
import tempfile
from pathlib import Path

import numpy

OUT = Path(__file__).resolve().parents[1] / "shoal-agent" / "src" / "rng" / "ziggurat.rs"
NAMES = ("ki_double", "wi_double", "fi_double")


def rodata(obj: Path) -> tuple[bytes, dict[str, int]]:
    """The object's ``.rodata`` bytes and the offsets of the three tables in it."""
    headers = subprocess.run(["objdump", "-h", str(obj)], capture_output=True, text=True,
                             check=True).stdout
    for line in headers.splitlines():
        parts = line.split()
        if len(parts) > 5 and parts[1] == ".rodata":
            size, offset = int(parts[2], 16), int(parts[5], 16)
            break
    else:
        raise SystemExit(f"{obj}: no .rodata section")
    data = obj.read_bytes()[offset:offset + size]
    symbols = subprocess.run(["objdump", "-t", str(obj)], capture_output=True, text=True,
                             check=True).stdout
    where = {}
    for line in symbols.splitlines():
        parts = line.split()
        if parts and parts[-1] in NAMES and ".rodata" in parts:
            where[parts[-1]] = int(parts[0], 16)
    if set(where) != set(NAMES):
        raise SystemExit(f"{obj}: tables not found (got {sorted(where)})")
    return data, where


def main() -> int:
    lib = Path(numpy.__file__).parent / "random" / "lib" / "libnpyrandom.a"
    with tempfile.TemporaryDirectory() as tmp:
        subprocess.run(["ar", "x", str(lib)], cwd=tmp, check=True)
        obj = next(Path(tmp).glob("*distributions.c.o"))
        data, where = rodata(obj)
    ki = struct.unpack("<256Q", data[where["ki_double"]:where["ki_double"] + 2048])
    wi = struct.unpack("<256d", data[where["wi_double"]:where["wi_double"] + 2048])
    fi = struct.unpack("<256d", data[where["fi_double"]:where["fi_double"] + 2048])
    def bits(x: float) -> int:
        return struct.unpack("<Q", struct.pack("<d", x))[0]

    lines = [
        "//! numpy's ziggurat tables for `standard_normal` (numpy/random/src/distributions/",
        f"//! ziggurat_constants.h, BSD-3-Clause), read from numpy {numpy.__version__}'s",
        "//! libnpyrandom.a by agents/rust/tools/ziggurat_tables.py. Do not edit by hand.",
        "//! One row per layer: the three numbers a draw that lands in the layer reads.",
        "",
        "/// Layer i of the ziggurat: numpy's `ki_double[i]`, `wi_double[i]`, `fi_double[i]`.",
        "pub struct Layer {",
        "    pub k: u64,",
        "    pub w: f64,",
        "    pub f: f64,",
        "}",
        "",
        "/// A layer from the bit patterns of its numbers (the doubles exactly as numpy has them).",
        "const fn layer(k: u64, w: u64, f: u64) -> Layer {",
        "    Layer { k, w: f64::from_bits(w), f: f64::from_bits(f) }",
        "}",
        "",
        "pub const LAYERS: [Layer; 256] = [",
        *(f"    layer({k:#018x}, {bits(w):#018x}, {bits(f):#018x}),"
          for k, w, f in zip(ki, wi, fi, strict=True)),
        "];",
        "",
    ]
    OUT.parent.mkdir(parents=True, exist_ok=True)
    OUT.write_text("\n".join(lines), encoding="utf-8")
    print(f"wrote {OUT}")
    return 0


if __name__ == "__main__":
    sys.exit(main())
