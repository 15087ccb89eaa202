"""rearrange layer."""
