"""The thin typer CLI: commands parse, call the core, render and map errors to exit codes."""
from gcs_planner.cli.app import main

main()
