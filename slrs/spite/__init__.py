"""spite layer."""
