"""Reviewing a session in Rerun: one layout (`layout`: the entity paths and the blueprint), the
agent's own log (`agent_log`), the bus recording's conversion onto the agent's timeline
(`bus_log`), and the plain-HTTP serving the web viewer loads both from (`serving`)."""
