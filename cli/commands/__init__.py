"""One module per ``coartic`` subcommand (see :mod:`cli.main`)."""
