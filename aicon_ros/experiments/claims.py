"""A claim of the paper as a computed check: where it stands in the paper, its words, the
numeric reading declared for it (what a sceptical reader would accept), whether the numbers
meet it, and the numbers.

Every part of `aicon-experiment paper` returns its claims in this form; `paper` collects them
into DIR/claims.json and the results document's claims table.
"""

from __future__ import annotations

FIG3 = "Fig. 3 (baseline comparison) caption"
FIG4 = "Fig. 4 (base scenario) caption"
FIG5 = "Fig. 5 (ablation) caption"
FIG6 = "Fig. 6 (extensions) caption"
SEC_A = "Results: Composition Enables the Task"
SEC_B = "Results: Composition Adapts Automatically"
SEC_C = "Results: Generalization Persists Under Modified Regularities"
SEC_SUM = "Results Summary"


def claim(cid, where, words, reading, holds, evidence):
    """{id, where, words, reading, claim, holds, evidence}; `claim` = words — reading (one
    line)."""
    return {"id": cid, "where": where, "words": words, "reading": reading,
            "claim": f"{words} — {reading}", "holds": bool(holds), "evidence": evidence}


def fmt_band(mean, ci, unit="", digits=3):
    """"0.123 [0.100, 0.150] unit"."""
    u = f" {unit}" if unit else ""
    return f"{mean:.{digits}f}{u} [{ci[0]:.{digits}f}, {ci[1]:.{digits}f}]"
