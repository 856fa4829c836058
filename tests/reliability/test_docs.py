"""docs/reliability.md lists every case the reliability suite tries (so the table stays current)."""

from __future__ import annotations

from pathlib import Path

from tests.reliability import test_arguments, test_faults, test_tampering

DOC = Path(__file__).resolve().parents[2] / "docs" / "reliability.md"


def test_every_case_is_in_the_docs():
    text = DOC.read_text(encoding="utf-8")
    cases = [case[0] for case in test_arguments.CASES]
    cases += list(test_tampering.DAMAGES)
    cases += list(test_faults.writers(Path("w"), Path("o")))
    cases += list(test_faults.INTERRUPTS)
    missing = [case for case in cases if case not in text]
    assert not missing, f"add these cases to {DOC}: {missing}"
