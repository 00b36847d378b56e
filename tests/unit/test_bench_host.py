"""The host facts every bench report carries: CPU model and SIMD flags from /proc/cpuinfo."""

from __future__ import annotations

from pathlib import Path

from glareguard.bench.host import SIMD_FLAGS, host_facts, parse_cpuinfo

CPUINFO = """processor\t: 0
vendor_id\t: GenuineIntel
model name\t: Intel(R) Xeon(R) Platinum 8375C CPU @ 2.90GHz
flags\t\t: fpu sse4_2 avx avx2 fma avx512f avx512bw avx512_vnni
processor\t: 1
model name\t: something else
flags\t\t: fpu
"""


def test_parse_takes_the_first_processor_and_only_the_simd_flags() -> None:
    model, simd = parse_cpuinfo(CPUINFO)
    assert model == "Intel(R) Xeon(R) Platinum 8375C CPU @ 2.90GHz"
    assert simd == ["sse4_2", "avx", "avx2", "fma", "avx512f", "avx512bw", "avx512_vnni"]
    assert parse_cpuinfo("") == (None, [])


def test_host_facts_from_a_file_and_without_one(tmp_path: Path) -> None:
    f = tmp_path / "cpuinfo"
    f.write_text(CPUINFO)
    facts = host_facts(f)
    assert facts["cpu_model"].startswith("Intel") and "avx512f" in facts["simd"]
    assert facts["cpu_count"] >= 1 and facts["processor"]
    missing = host_facts(tmp_path / "nope")
    assert missing["cpu_model"] is None and missing["simd"] is None
    assert set(SIMD_FLAGS) >= set(facts["simd"])
