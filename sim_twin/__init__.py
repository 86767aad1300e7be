"""The pybullet digital twin of the LoCoBot: world, robot model, people and scenarios, the twin
node, the task (`sim_twin.task`) and gymnasium environments. Importing this package loads
nothing: the environments are registered by `sim_twin.registration` (an entry point, and the
`"sim_twin.registration:EaseTrack-Room-v0"` form of `gymnasium.make`)."""
