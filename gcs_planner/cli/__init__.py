"""The thin typer CLI: commands parse, call the core, render and map errors to exit codes."""
