"""``python -m sitl_mock``: the same as ``gcs-planner mock``."""

import typer

from gcs_planner.cli.mock_cmd import mock

if __name__ == "__main__":
    typer.run(mock)
