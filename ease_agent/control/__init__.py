"""EASE control: motion primitives, the Q-network, rewards, learning, the target and command
filters, steering."""
