"""Device protocols: Kobuki, Dynamixel Protocol 2.0, CiA 402 over CANopen."""
