from gcs_planner.cli.app import app

app()
