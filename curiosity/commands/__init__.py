"""Subcommands of ``ane`` that belong to the world and the agent (see ``curiosity.cli``)."""
