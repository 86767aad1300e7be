"""Links to devices: serial ports (termios, no pyserial) and CAN buses (python-can)."""
