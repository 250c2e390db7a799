"""Scenarios: the planning problem (schema), read from TOML, written back, and the embedded list.

- :mod:`~gcs_planner.scenario.schema`: the frozen dataclasses and their validation (pure);
- :mod:`~gcs_planner.scenario.reader`: TOML text / tree -> :class:`Scenario`, key by key;
- :mod:`~gcs_planner.scenario.writer`: :class:`Scenario` tree -> TOML text;
- :mod:`~gcs_planner.scenario.embedded`: the embedded scenarios and :func:`load_scenario`;
- :mod:`~gcs_planner.scenario.terrain`, :mod:`~gcs_planner.scenario.formation`: the terrain models
  and the formation slots a scenario is made of.

The public names stay importable from ``gcs_planner.scenario`` (``from gcs_planner.scenario import
load_scenario``).
"""

from gcs_planner.scenario.embedded import embedded_names, list_scenarios, load_scenario, scenario_toml_text
from gcs_planner.scenario.reader import scenario_from_dict
from gcs_planner.scenario.schema import (DEFAULT_COORD_PENALTY, DEFAULT_SCENARIO, Bounds, CostWeights, Formation,
                                         FormationKind, GeoOrigin, NoFlyZone, Scenario, VehicleLimits)
from gcs_planner.scenario.writer import to_toml

__all__ = [
    "DEFAULT_COORD_PENALTY",
    "DEFAULT_SCENARIO",
    "Bounds",
    "CostWeights",
    "Formation",
    "FormationKind",
    "GeoOrigin",
    "NoFlyZone",
    "Scenario",
    "VehicleLimits",
    "embedded_names",
    "list_scenarios",
    "load_scenario",
    "scenario_from_dict",
    "scenario_toml_text",
    "to_toml",
]
