"""The end-to-end pipeline (Fig. 4) and the paper's experiments (Section 5)."""
