"""Recording the bus to MCAP, salvaging an interrupted recording, and playing one back."""
