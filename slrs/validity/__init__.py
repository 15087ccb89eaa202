"""validity layer."""
