"""The run diagnosis sums up its contact blocks the way docs/results.md reports them."""

import sys
from pathlib import Path

import numpy as np

sys.path.insert(0, str(Path(__file__).resolve().parents[1] / "experiments"))
import diagnose_run


def test_the_contact_summary_counts_the_leads_of_the_last_whole_blocks():
    touched = np.zeros(1250, dtype=bool)
    wrong = np.zeros(1250, dtype=bool)
    touched[0:20] = True  # block 0: named 0.2, other 0.0
    wrong[100:130] = True  # block 1: named 0.0, other 0.3
    touched[200:210] = wrong[200:210] = True  # block 2: a tie at 0.1
    touched[1200:1250] = True  # a part block, left out of the leads
    lines = diagnose_run.contact_summary(touched, wrong, block=100, last=3)
    assert lines[0] == f"  blocks of 1000: named object {0.03:.3g} / {50 / 250:.3g}"
    assert lines[1] == f"  blocks of 1000: wrong-object contact {0.04:.3g} / {0.0:.3g}"
    # the last 3 whole blocks of 100 are 9, 10 and 11: all empty, so tied
    assert lines[2].endswith("leads in 0, the other in 0, tied in 3")
    lines = diagnose_run.contact_summary(touched, wrong, block=100, last=12)
    assert (
        lines[2] == "  of the last 12 blocks of 100: the named object leads in 1, the other in 1, tied in 10"
    )
