"""Protocol fuzzing of the firmware core: firmware/host/fuzz_parser.c built with AddressSanitizer
and UBSan (any report aborts), 10^6 random, mutated and refused frames; nothing but error
counters may change. Also: the core compiles warning-free as strict C99, for the host and,
when avr-gcc is installed, for the ATmega2560."""

from __future__ import annotations

import re
import subprocess
from pathlib import Path

import pytest

ROOT = Path(__file__).resolve().parents[1]
CORE = ROOT / "firmware" / "core"
HOST = ROOT / "firmware" / "host"
STRICT = ["-std=c99", "-pedantic", "-Wall", "-Wextra", "-Werror"]
FRAMES = 1_000_000

def test_fuzz_parser_with_sanitizers(tmp_path):
    exe = tmp_path / "fuzz_parser"
    subprocess.run(["gcc", *STRICT, "-O1", "-g", "-fsanitize=address,undefined",
                    "-fno-sanitize-recover=all", f"-I{CORE}", f"-I{HOST}",
                    str(HOST / "fuzz_parser.c"), *map(str, sorted(CORE.glob("*.c"))),
                    "-lm", "-o", str(exe)], check=True, capture_output=True, text=True)
    r = subprocess.run([str(exe), str(FRAMES), "12345"], capture_output=True, text=True,
                       timeout=600)
    assert r.returncode == 0, r.stdout + r.stderr
    assert r.stderr == ""  # no sanitizer report
    assert r.stdout.splitlines()[-1] == "OK"
    counts = dict(re.findall(r"(\w+) (\d+)", r.stdout.splitlines()[0]))
    assert int(counts["frames"]) == FRAMES
    # every class of damage was exercised
    for k in ("good_crc", "bad_crc", "bad_len", "unknown_or_bad_size", "refused"):
        assert int(counts[k]) > 10_000, k
    print(r.stdout)


@pytest.mark.parametrize("src", sorted(p.name for p in CORE.glob("*.c")))
def test_core_compiles_strict_host(src, tmp_path):
    subprocess.run(["gcc", *STRICT, "-Wshadow", "-O2", f"-I{CORE}", "-c", str(CORE / src),
                    "-o", str(tmp_path / "x.o")], check=True)


@pytest.mark.parametrize("src", sorted(p.name for p in CORE.glob("*.c")))
def test_core_compiles_strict_avr(src, tmp_path):
    subprocess.run(["avr-gcc", "-mmcu=atmega2560", "-DF_CPU=16000000UL", "-Os", *STRICT,
                    f"-I{CORE}", "-c", str(CORE / src), "-o", str(tmp_path / "x.o")],
                   check=True)


def test_core_has_no_heap_and_no_avr_header():
    for p in [*CORE.glob("*.c"), *CORE.glob("*.h")]:
        text = p.read_text()
        assert not re.search(r"\b(malloc|calloc|realloc|free)\s*\(", text), p.name
        assert "<avr/" not in text, p.name
