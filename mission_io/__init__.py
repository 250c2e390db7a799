"""Mission items, file formats (.plan, QGC WPL 110, fleet.json) and the MAVLink mission protocol."""
