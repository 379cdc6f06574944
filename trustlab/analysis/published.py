"""The study's published Tables I-III (Kirtay et al., ICDL 2021), as printed in the paper.

Reference values to compare an analysis of the study's recordings against; never used to
produce a table. ``tests/analysis`` checks this transcription against the paper's text.
Table II prints each run's final states as one cycle, then any further cycle in brackets:
``0*, 14, 6, [7]`` is the cycle 0 -> 14 -> 6 -> 0 and the self-loop 7.
"""

from __future__ import annotations

#: Table I: final cumulative reward over five runs (min, max, std, avg, 1 decimal) and total interactions
TABLE_I: dict[str, dict[str, float]] = {
    "random": {"min": 40.0, "max": 92.0, "std": 18.3, "avg": 72.8, "interactions": 1063},
    "less-reliable": {"min": 74.0, "max": 100.0, "std": 10.5, "avg": 88.4, "interactions": 1024},
    "reliable": {"min": 72.0, "max": 126.0, "std": 22.6, "avg": 105.2, "interactions": 982},
}

#: Table II: the final-state cycles of each run (runs 1..5 of the paper = runs 0..4 here)
TABLE_II: dict[str, list[list[list[int]]]] = {
    "random": [
        [[9, 17, 10]],
        [[0, 16, 4, 17]],
        [[0, 6, 7, 4], [3, 13, 17]],
        [[0, 14, 6], [7]],
        [[0, 1, 6, 7, 2, 3]],
    ],
    "less-reliable": [
        [[1, 4]],
        [[1, 12, 14, 17]],
        [[1, 17, 11, 3, 4, 7]],
        [[0, 18, 8, 7], [17]],
        [[1, 12, 4, 8]],
    ],
    "reliable": [
        [[0, 12, 11, 13, 1]],
        [[0, 7, 1, 10, 9, 8]],
        [[1, 14, 11, 13, 17]],
        [[0, 6, 1, 16]],
        [[0, 7, 1, 11, 4]],
    ],
}

#: Table III: correct / wrong actions of each run's greedy policy, and the percentage correct
TABLE_III: dict[str, dict[str, list[int] | int]] = {
    "random": {"correct": [16, 18, 17, 18, 17], "wrong": [4, 2, 3, 2, 3], "correct_pct": 86},
    "less-reliable": {"correct": [17, 17, 14, 19, 19], "wrong": [3, 3, 6, 1, 1], "correct_pct": 86},
    "reliable": {"correct": [16, 18, 19, 19, 19], "wrong": [4, 2, 1, 1, 1], "correct_pct": 91},
}

#: Section V: "the following energy-based ranking is formed: Less reliable > Random > Reliable"
#: (the average energy of the final states, highest first)
FINAL_STATE_ENERGY_RANKING = ["less-reliable", "random", "reliable"]
