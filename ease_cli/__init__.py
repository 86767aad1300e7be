"""The `ease` command line."""
