"""slrs: semi-lazy rearrangement planning with SPITE dynamic roadmaps."""
__version__ = "0.1.0"
