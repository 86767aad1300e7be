"""LoCoBot drivers: Kobuki or CANopen base, Dynamixel arm and pan/tilt, camera."""
