"""Command-line interface (console script ``lpalfd``)."""
