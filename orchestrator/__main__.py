"""Command-line interface: python -m orchestrator COMMAND ..."""

from __future__ import annotations

from .cli.main import console_main

console_main()
