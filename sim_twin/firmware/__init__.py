"""Emulated device firmware: the real protocols on real kinds of link, backed by a body model."""
