"""EASE control: the Q-network, rewards, and (with their issue) learning and the command filter."""
