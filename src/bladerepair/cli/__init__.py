"""The ``bladerepair`` command line: one thin module per subcommand."""
