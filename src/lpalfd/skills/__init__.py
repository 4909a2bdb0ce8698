"""Skill encoding: Dynamic Movement Primitives (Section 4.4, Eqs. 13-17)."""
