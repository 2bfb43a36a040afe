"""Subcommands of the ``reactive-stepping`` CLI (see :mod:`reactive_stepping.cli.main`)."""
