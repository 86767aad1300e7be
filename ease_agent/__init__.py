"""The EASE agent: perception, events, control and the real-time runtime, the review log."""

#: The `source` of every velocity command the agent publishes: how a recording tells the
#: agent's commands (and so when it ran) from a teleoperator's or a test's.
COMMAND_SOURCE = "ease_agent"
