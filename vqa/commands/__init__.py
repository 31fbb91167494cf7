"""Subcommands of ``ane`` that belong to learned perception (registered as entry points)."""
