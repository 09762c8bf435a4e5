"""The `tia` subcommands, one module each with a ``run(args)`` that returns the exit code.

`tia_drake.cli` builds the argument parser without importing these, and imports only the module of the
command being run, so `tia --help` and a mistyped option answer at once instead of after Drake, torch and
OpenCV have loaded.
"""
