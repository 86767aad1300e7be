"""Emulated firmware: the virtual Kobuki, Dynamixel bus and CiA 402 wheel drives on real
pseudo-terminals and python-can's virtual bus, so the drivers run against them as against the
hardware. Beside `drivers`, not inside the twin: an emulator process loads no pybullet, gymnasium
or agent (the twin backs these same emulators with its physics in device mode)."""
