"""`ease doctor`: bringing up the real robot. Each check says pass or fail and what to do: the
serial ports, the Kobuki's versions, the Dynamixel bus against the robot description, the
camera, the CAN drives, the bus (router, certificates) and the clock offset between machines."""
