"""Subcommands of the ``avlib`` command line (see :mod:`avlib.cli`)."""
