"""roadmap layer."""
