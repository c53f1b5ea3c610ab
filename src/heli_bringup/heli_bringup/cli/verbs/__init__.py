"""One module per verb: NAME (or NAMES), HELP, add_arguments(parser), main(args) -> exit code."""
