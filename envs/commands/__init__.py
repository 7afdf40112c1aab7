"""The bodies of the ``lmds-bench`` subcommands (:mod:`envs.cli` builds the parser)."""
