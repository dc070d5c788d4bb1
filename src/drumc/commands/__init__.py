"""One module per `drumc` subcommand; see drumc.cli."""
