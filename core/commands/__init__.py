"""One module per ``coartic`` subcommand (see :mod:`core.cli`)."""
