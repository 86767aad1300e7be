"""The EASE agent: perception, events, control and the real-time runtime (their issues)."""
