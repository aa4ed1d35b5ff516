"""The ``platoon`` command and its subcommands."""
