"""Handwriting data sets (2Dletters, LASA) and their placement in the human workspace."""
