"""The pybullet digital twin of the LoCoBot (its issue)."""
