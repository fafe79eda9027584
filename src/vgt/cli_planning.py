"""Planning commands of the CLI (``plan``, ``reproduce``, ``move``); filled in as planners land."""

from __future__ import annotations


def add_commands(sub, common) -> None:
    """Register the planning sub-commands on ``sub``."""
