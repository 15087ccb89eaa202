"""grasping layer."""
