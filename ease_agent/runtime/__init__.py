"""The real-time agent process (`ease agent`)."""
