"""The paper's numbers that the reproduction is judged against, each with its source line.

Line numbers refer to ``paper/aapd-paper.tex`` (DESIGN.md: the spec). Table 2 is
``table:10R_S_Med`` (lines 377-395), Table 3 is ``table:AAPD`` (lines 531-550).
"""

from __future__ import annotations

from typing import NamedTuple

__all__ = [
    "COMPARISON_FBETA",
    "COMPLETE_FAILURE",
    "D0_BEST_RANGE",
    "DIAGNOSIS",
    "FORAGING_RANGE",
    "TABLE2",
    "TABLE2_SOURCE",
    "TABLE3",
    "TABLE3_SOURCE",
    "Y_SIZES",
    "PaperValue",
]


class PaperValue(NamedTuple):
    """A number quoted by the paper and the line it comes from."""

    value: float
    source: str


TABLE2_SOURCE = "aapd-paper.tex:386-388 (table:10R_S_Med)"

#: Table 2: (channel, healthy lower bound, order) -> (Ψ_T, Ψ_F, δ) medians.
TABLE2: dict[tuple[str, float, int], tuple[float, float, float]] = {
    ("motor", 0.75, 0): (0.67, 0.0, 0.45),
    ("motor", 0.75, 1): (0.85, 0.0, 0.57),
    ("motor", 0.75, 2): (0.85, 0.0, 0.57),
    ("motor", 0.85, 0): (0.78, 0.0, 0.53),
    ("motor", 0.85, 1): (0.86, 0.0, 0.60),
    ("motor", 0.85, 2): (0.86, 0.0, 0.60),
    ("motor", 0.95, 0): (0.64, 0.0, 0.40),
    ("motor", 0.95, 1): (0.79, 0.0, 0.54),
    ("motor", 0.95, 2): (0.82, 0.0, 0.57),
    ("sensor", 0.75, 0): (0.85, 0.0, 0.54),
    ("sensor", 0.75, 1): (0.85, 0.0, 0.59),
    ("sensor", 0.75, 2): (0.97, 0.0, 0.69),
    ("sensor", 0.85, 0): (0.80, 0.0, 0.53),
    ("sensor", 0.85, 1): (0.86, 0.0, 0.55),
    ("sensor", 0.85, 2): (0.93, 0.0, 0.64),
    ("sensor", 0.95, 0): (0.79, 0.0, 0.61),
    ("sensor", 0.95, 1): (0.84, 0.0, 0.63),
    ("sensor", 0.95, 2): (1.00, 0.0, 0.74),
}

TABLE3_SOURCE = "aapd-paper.tex:540-543 (table:AAPD)"

#: Table 3: (algorithm, arena, N) -> AAPD median resources as a fraction of best-d0.
TABLE3: dict[tuple[str, str, int], float] = {
    ("GPF", "empty", 10): 0.80,
    ("LPF", "empty", 10): 0.89,
    ("GPF", "constrained", 10): 0.97,
    ("LPF", "constrained", 10): 0.95,
    ("GPF", "empty", 20): 0.70,
    ("LPF", "empty", 20): 0.90,
    ("GPF", "constrained", 20): 0.85,
    ("LPF", "constrained", 20): 0.85,
}

#: Sizes of the learned repertoires (unique paratopes).
Y_SIZES: dict[str, PaperValue] = {
    "Y_M.1": PaperValue(99, "aapd-paper.tex:367"),
    "Y_S.1": PaperValue(93, "aapd-paper.tex:367"),
    "Y_M.2": PaperValue(101, "aapd-paper.tex:367"),
    "Y_S.2": PaperValue(109, "aapd-paper.tex:367"),
    "Y_M.C": PaperValue(11, "aapd-paper.tex:482"),
    "Y_S.C": PaperValue(14, "aapd-paper.tex:482"),
}

#: Fig. 9 (first order, motor, online): shares of detections and diagnoses.
DIAGNOSIS: dict[str, PaperValue] = {
    "both_share": PaperValue(0.75, "aapd-paper.tex:457 (75% of detections: both motors)"),
    "fp_share": PaperValue(0.02, "aapd-paper.tex:459 (false positives 2% of detections)"),
    "accuracy": PaperValue(0.79, "aapd-paper.tex:459 (79% correct of all diagnoses)"),
    "incorrect": PaperValue(0.12, "aapd-paper.tex:459 (12% incorrect)"),
    "accuracy_without_fp": PaperValue(0.87, "aapd-paper.tex:459 (~87% without FP)"),
}

#: Fig. 10 / text: zeroth order on complete failures at N = 10 (Ψ_T, Ψ_F).
COMPLETE_FAILURE: dict[str, tuple[float, float, str]] = {
    "H1": (1.0, 0.0, "aapd-paper.tex:484,582 (Ψ_T = 1, Ψ_F = 0 for all N)"),
    "H2": (1.0, 0.0, "aapd-paper.tex:484,582 (Ψ_T = 1, Ψ_F = 0 for all N)"),
    "H3": (1.0, 0.0, "aapd-paper.tex:485,582 (consistent only at N = 10)"),
}

#: §Comparisons: F_β quoted for AAPD (ours in the paper) and the other models (median
#: ranges read off Carminati et al. Fig. 1B, dispersion). (low, high) per model and fault.
COMPARISON_FBETA: dict[tuple[str, str], tuple[float, float]] = {
    ("AAPD (paper)", "motor"): (1.0, 1.0),
    ("AAPD (paper)", "sensor"): (1.0, 1.0),
    ("ML-B", "motor"): (1.0, 1.0),
    ("ML-N", "motor"): (1.0, 1.0),
    ("CRM-B", "motor"): (0.80, 0.85),
    ("ML-B", "sensor"): (0.4, 0.7),
    ("ML-N", "sensor"): (0.4, 0.7),
    ("CRM-B", "sensor"): (0.4, 0.7),
}
COMPARISON_SOURCE = "aapd-paper.tex:582"
__all__ += ["COMPARISON_SOURCE"]

#: Fig. 5: best d0 range for resources (0.7 ≤ d0 ≤ 0.8; 0.75 chosen), line 310.
D0_BEST_RANGE = PaperValue(0.75, "aapd-paper.tex:310 (best 0.7 ≤ d0 ≤ 0.8; sharp drop ≤ 0.3)")

#: Fig. 13: AAPD keeps 70 %-97 % of the best-d0 performance, line 567.
FORAGING_RANGE = (0.70, 0.97, "aapd-paper.tex:567")
