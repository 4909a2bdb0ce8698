"""The transfer chain for any robot: babbling + teacher + demonstrations -> skill."""
