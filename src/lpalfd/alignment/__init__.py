"""Alignment between domains: rough alignment of Gaussians (Eqs. 1-2), Procrustes Analysis
(Eqs. 6-9) and Local Procrustes Analysis (Algorithms 1-4, Eqs. 3-12)."""
