"""The ``coartic`` command line (``cli.main``); it may use both ``core`` and ``gui``."""
