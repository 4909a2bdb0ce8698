"""The paper's routes and published numbers (Table 2), in one place."""

from __future__ import annotations

__all__ = ["PAPER_TABLE2", "ROUTES", "ROUTE_TITLES"]

ROUTES = ("human-meka", "pr2-meka-refined", "human-pr2-meka-unrefined")
ROUTE_TITLES = {
    "human-meka": "Human -> Meka",
    "pr2-meka-refined": "PR2 -> Meka (refined)",
    "human-pr2-meka-unrefined": "Human -> PR2 -> Meka (unrefined)",
}
#: The paper's Table 2 (metres): mean and standard deviation.
PAPER_TABLE2 = {
    "human-meka": {"mapping": (0.0045, 0.0008), "encoding": (0.0140, 0.0013)},
    "pr2-meka-refined": {"mapping": (0.0062, 0.0041), "encoding": (0.0138, 0.0005)},
    "human-pr2-meka-unrefined": {"mapping": (0.0152, 0.0035), "encoding": (0.0192, 0.0012)},
}
