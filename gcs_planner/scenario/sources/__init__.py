"""Zone and area files read into geographic zones (pure: no I/O beyond reading the file).

- :mod:`~gcs_planner.scenario.sources.model`: :class:`GeoPolygon`, :class:`GeoCircle`,
  :class:`Height`, :class:`ZoneFile` (what every reader returns);
- :mod:`~gcs_planner.scenario.sources.rings`: ring cleaning and the checks (antimeridian, pole,
  self-intersection, holes), orientation;
- :mod:`~gcs_planner.scenario.sources.props`: floor / ceiling / radius / name properties;
- :mod:`~gcs_planner.scenario.sources.geojson`, :mod:`~gcs_planner.scenario.sources.kml`: the
  readers.  A QGC ``.plan``'s geoFence is read by ``mission_io.fence_zones`` (it reuses the
  ``.plan`` reader of mission_io, a layer below this one).
"""

from gcs_planner.scenario.sources.geojson import parse_geojson, read_geojson
from gcs_planner.scenario.sources.kml import parse_kml, read_kml
from gcs_planner.scenario.sources.model import AltRef, GeoCircle, GeoPolygon, Height, ZoneFile

__all__ = ["AltRef", "GeoCircle", "GeoPolygon", "Height", "ZoneFile", "parse_geojson", "parse_kml", "read_geojson",
           "read_kml"]
