"""One module per `ease` subcommand that exists."""
