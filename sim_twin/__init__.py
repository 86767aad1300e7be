"""The pybullet digital twin of the LoCoBot: world, robot model, people and scenarios, the twin
node, firmware emulators and gymnasium environments (`EaseTrack-Room-v0`, ...)."""

from sim_twin.registration import register_environments

register_environments()
