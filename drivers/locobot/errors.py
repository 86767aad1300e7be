"""Errors a driver ends with."""


class DeviceRefused(RuntimeError):
    """The device is there but cannot be used (missing servos, wrong firmware): do not retry."""
