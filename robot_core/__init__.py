"""The robot itself, below every driver, emulator and the twin: the LoCoBot's description
(servos, joints, limits, wheel geometry), one differential drive, the base's safety rules, the
command intakes every base shares, one status publisher and rate meters. It imports only
`firmware_bridge` (the bus and the wire protocols)."""
