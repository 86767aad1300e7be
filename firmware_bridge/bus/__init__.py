"""The Zenoh bus contract: topic registry, typed messages, session profiles, node helper."""
