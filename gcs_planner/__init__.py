"""gcs-planner: plan, export and fly synchronized UAV formation paths (NI-GWO, MAVLink).

The planning core (scenario, model, optimize, planner, dwa, simulate, vehicle_model) does no I/O and
imports neither pymavlink, mavsdk, typer nor matplotlib; see docs/architecture.md.
"""

__version__ = "0.1.0"
