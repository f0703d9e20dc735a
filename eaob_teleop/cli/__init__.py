"""Command-line programs (console_scripts): each module has a ``main(argv=None) -> int``.

- :mod:`eaob_teleop.cli.scenario`: ``eaob-scenario run|list`` (offline scenario runner).
"""
