"""Teach your own robot: babbling data in, a skill out, with no robot model."""
