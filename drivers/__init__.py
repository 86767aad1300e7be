"""Robot drivers, one package per robot."""
