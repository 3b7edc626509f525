"""One module per ``auvctl`` subcommand (argument set-up and run function)."""
