"""Zone readers: GeoJSON, KML / KMZ and a QGC .plan's geoFence -> geographic zones and areas.

Each accepted shape reads to the zones meant (orientation normalised, heights with their
reference); each refused one fails with one line naming the file and the feature.
"""

from __future__ import annotations

import json
import zipfile

import pytest

from gcs_planner.errors import GcsPlannerError, MissionFormatError, ZoneFileError
from gcs_planner.scenario.sources import AltRef, GeoCircle, GeoPolygon, Height, parse_geojson, read_geojson, read_kml
from gcs_planner.scenario.sources.rings import local_xy_m
from gcs_planner.plan import ring_area_m2
from mission_io.fence_zones import read_plan_fence, read_zone_file

# a U (concave), lon/lat, drawn clockwise with the closing vertex (RFC 7946 wants CCW: not trusted)
U_LONLAT = [[8.5460, 47.3985], [8.5460, 47.3995], [8.5465, 47.3995], [8.5465, 47.3989], [8.5470, 47.3989],
            [8.5470, 47.3995], [8.5475, 47.3995], [8.5475, 47.3985], [8.5460, 47.3985]]
SQUARE = [[8.50, 47.00], [8.51, 47.00], [8.51, 47.01], [8.50, 47.01]]
HOLE = [[8.504, 47.004], [8.506, 47.004], [8.506, 47.006], [8.504, 47.006]]


def _feature(geometry, **props):
    return {"type": "Feature", "properties": props, "geometry": geometry}


def _fc(*features):
    return {"type": "FeatureCollection", "features": list(features)}


def _write(tmp_path, name, tree):
    p = tmp_path / name
    p.write_text(json.dumps(tree) if not isinstance(tree, str) else tree)
    return p


def _ccw(ring) -> bool:
    return ring_area_m2(local_xy_m([ring])[0]) > 0


def _refused(path, *must_say, cls=ZoneFileError):
    with pytest.raises(cls) as ei:
        read_zone_file(path)
    msg = str(ei.value)
    assert "\n" not in msg and path.name in msg, msg
    for s in must_say:
        assert s in msg, msg
    return msg


# ------------------------------------------------------------------ GeoJSON
def test_geojson_concave_polygon_is_normalised_and_keeps_its_heights(tmp_path):
    p = _write(tmp_path, "z.geojson", _fc(_feature({"type": "Polygon", "coordinates": [U_LONLAT]}, name="hangar",
                                                   floor_agl_m=10, ceiling_amsl_m=620)))
    zf = read_geojson(p)
    (z,) = zf.zones
    assert isinstance(z, GeoPolygon) and z.name == "hangar" and zf.areas == ()
    assert len(z.outer_deg) == 8 and _ccw(z.outer_deg)  # closing vertex dropped, turned counter-clockwise
    assert set(z.outer_deg) == {(lat, lon) for lon, lat in U_LONLAT}
    assert z.floor == Height(value_m=10.0, ref=AltRef.AGL) and z.ceiling == Height(value_m=620.0, ref=AltRef.AMSL)
    assert z.toml_table() == {"name": "hangar", "points_deg": [list(v) for v in z.outer_deg],
                              "floor_agl_m": 10.0, "ceiling_amsl_m": 620.0}


def test_geojson_hole_multipolygon_point_and_bare_geometry(tmp_path):
    tree = _fc(
        _feature({"type": "Polygon", "coordinates": [SQUARE, HOLE[::-1]]}, name="stadium"),
        _feature({"type": "MultiPolygon", "coordinates": [[U_LONLAT], [SQUARE]]}, name="prison"),
        _feature({"type": "Point", "coordinates": [8.52, 47.0]}, radius_m=40, upperLimit=400, uom="FT",
                 upperVerticalReference="AMSL"),
    )
    zf = read_geojson(_write(tmp_path, "z.geojson", tree))
    stadium, p0, p1, mast = zf.zones
    assert len(stadium.holes_deg) == 1 and not _ccw(stadium.holes_deg[0]) and _ccw(stadium.outer_deg)
    assert (p0.name, p1.name) == ("prison #0", "prison #1")
    assert isinstance(mast, GeoCircle) and mast.radius_m == 40.0
    assert mast.ceiling == Height(value_m=pytest.approx(121.92), ref=AltRef.AMSL)
    bare = parse_geojson(json.dumps({"type": "Polygon", "coordinates": [SQUARE]}), "b.geojson")
    assert len(bare.zones) == 1


def test_geojson_property_spellings(tmp_path):
    def one(**props):
        g = {"type": "Polygon", "coordinates": [SQUARE]}
        return read_geojson(_write(tmp_path, "p.geojson", _fc(_feature(g, **props)))).zones[0]

    z = one(lowerLimit="SFC", upperLimit="UNL")
    assert z.floor is None and z.ceiling is None
    z = one(lower_limit=30, upper_limit=120, verticalReference="MSL")
    assert z.floor == Height(value_m=30.0, ref=AltRef.AMSL) and z.ceiling.ref is AltRef.AMSL
    z = one(ceiling=120)  # no reference: above the ground
    assert z.ceiling == Height(value_m=120.0, ref=AltRef.AGL)
    a = read_geojson(_write(tmp_path, "a.geojson", _fc(_feature({"type": "Polygon", "coordinates": [SQUARE]},
                                                                inclusion=True))))
    assert a.zones == () and len(a.areas) == 1


@pytest.mark.parametrize("geometry, props, must_say", [
    ({"type": "Polygon", "coordinates": [[[179.9, 10], [-179.9, 10], [-179.9, 11], [179.9, 11]]]}, {},
     "crosses the antimeridian"),
    ({"type": "Polygon", "coordinates": [[[-170, 80], [-90, 80], [0, 80], [90, 80], [170, 80]]]}, {},
     "north pole"),
    ({"type": "Polygon", "coordinates": [[[0, 0], [1, 1], [1, 0], [0, 1]]]}, {}, "not simple"),
    ({"type": "Polygon", "coordinates": [[[0, 0], [1, 1], [0, 0]]]}, {}, "at least 3"),
    ({"type": "Polygon", "coordinates": [SQUARE, [[8.6, 47.2], [8.61, 47.2], [8.61, 47.21]]]}, {},
     "not inside the outer ring"),
    ({"type": "Point", "coordinates": [8.5, 47.0]}, {}, "radius"),
    ({"type": "LineString", "coordinates": SQUARE}, {}, "'LineString' geometry is not a zone"),
    ({"type": "Polygon", "coordinates": [SQUARE]}, {"floor": 100, "ceiling": 50}, "not above floor"),
    ({"type": "Polygon", "coordinates": [SQUARE]}, {"ceiling": 50, "upperLimit": 60}, "name the same limit"),
    ({"type": "Polygon", "coordinates": [SQUARE]}, {"ceiling": 50, "reference": "WGS84"}, "ellipsoid"),
    ({"type": "Polygon", "coordinates": [SQUARE]}, {"ceiling": 50, "uom": "FL"}, "flight levels"),
])
def test_geojson_refusals_name_the_file_and_the_feature(tmp_path, geometry, props, must_say):
    ok = _feature({"type": "Polygon", "coordinates": [SQUARE]}, name="fine")
    p = _write(tmp_path, "bad.geojson", _fc(ok, _feature(geometry, name="culprit", **props)))
    _refused(p, must_say, "feature 1 'culprit'")


def test_geojson_malformed_files(tmp_path):
    _refused(_write(tmp_path, "a.geojson", '{"type": "FeatureCollection", "features": [}'), "invalid JSON at line 1")
    _refused(_write(tmp_path, "b.geojson", '{"type": "Polygon", "coordinates": [[[NaN, 1]]]}'), "NaN")
    _refused(_write(tmp_path, "c.geojson", "[" * 100_000 + "]" * 100_000), "nested too deeply")
    _refused(_write(tmp_path, "d.geojson", _fc()), "holds no zone")
    _refused(tmp_path / "missing.geojson", "no such file")


# ------------------------------------------------------------------ KML
def _kml(body: str, ns: bool = True) -> bytes:
    head = '<kml xmlns="http://www.opengis.net/kml/2.2">' if ns else "<kml>"
    return f'<?xml version="1.0" encoding="UTF-8"?>{head}<Document><Folder>{body}</Folder></Document></kml>'.encode()


def _coords(ring, alt=None):
    return " ".join(f"{lon},{lat}" + ("" if alt is None else f",{alt}") for lon, lat in ring)


def _placemark(name, geometry, data=""):
    ext = f"<ExtendedData>{data}</ExtendedData>" if data else ""
    return f"<Placemark><name>{name}</name>{ext}{geometry}</Placemark>"


def _polygon(outer, holes=(), mode=None, alt=None):
    m = f"<altitudeMode>{mode}</altitudeMode>" if mode else ""
    inner = "".join(f"<innerBoundaryIs><LinearRing><coordinates>{_coords(h, alt)}</coordinates></LinearRing>"
                    f"</innerBoundaryIs>" for h in holes)
    return (f"<Polygon><extrude>1</extrude>{m}<outerBoundaryIs><LinearRing><coordinates>{_coords(outer, alt)}"
            f"</coordinates></LinearRing></outerBoundaryIs>{inner}</Polygon>")


def test_kml_polygons_with_holes_altitude_modes_and_extended_data(tmp_path):
    body = (_placemark("stadium", _polygon(SQUARE, [HOLE], mode="relativeToGround", alt=90))
            + _placemark("tower", _polygon(U_LONLAT, mode="absolute", alt=610))
            + _placemark("field", _polygon(SQUARE))
            + _placemark("blocks", f"<MultiGeometry>{_polygon(SQUARE)}{_polygon(U_LONLAT)}</MultiGeometry>",
                         '<Data name="floor_amsl_m"><value>500</value></Data>'
                         '<Data name="ceiling_amsl_m"><value>560</value></Data>')
            + _placemark("mast", "<Point><coordinates>8.52,47.0,0</coordinates></Point>",
                         '<SchemaData><SimpleData name="radius_m">25</SimpleData></SchemaData>'))
    p = tmp_path / "z.kml"
    p.write_bytes(_kml(body))
    stadium, tower, field, b0, b1, mast = read_kml(p).zones
    assert stadium.ceiling == Height(value_m=90.0, ref=AltRef.AGL) and len(stadium.holes_deg) == 1
    assert tower.ceiling == Height(value_m=610.0, ref=AltRef.AMSL) and _ccw(tower.outer_deg)
    assert field.ceiling is None and field.floor is None  # clampToGround: no height
    assert (b0.name, b1.name) == ("blocks #0", "blocks #1")
    assert b0.floor == Height(value_m=500.0, ref=AltRef.AMSL) and b1.ceiling.value_m == 560.0
    assert isinstance(mast, GeoCircle) and mast.radius_m == 25.0
    q = tmp_path / "plain.kml"  # no namespace (old writers)
    q.write_bytes(_kml(_placemark("a", _polygon(SQUARE)), ns=False))
    assert len(read_kml(q).zones) == 1


def test_kmz_reads_its_doc_kml(tmp_path):
    p = tmp_path / "z.kmz"
    with zipfile.ZipFile(p, "w") as z:
        z.writestr("doc.kml", _kml(_placemark("a", _polygon(U_LONLAT))))
    assert len(read_zone_file(p).zones) == 1


def test_kml_refusals(tmp_path):
    def bad(name, data):
        p = tmp_path / name
        p.write_bytes(data)
        return p

    laughs = (b'<?xml version="1.0"?><!DOCTYPE kml [<!ENTITY a "aaaaaaaaaa"><!ENTITY b "&a;&a;&a;&a;&a;&a;">]>'
              b"<kml><Placemark><name>&b;</name></Placemark></kml>")
    _refused(bad("laughs.kml", laughs), "document type declaration")
    _refused(bad("line.kml", _kml(_placemark("road", f"<LineString><coordinates>{_coords(SQUARE)}</coordinates>"
                                                     f"</LineString>"))), "placemark 0 'road'", "not a zone")
    _refused(bad("cross.kml", _kml(_placemark("ok", _polygon(SQUARE)) + _placemark(
        "bow", _polygon([[0, 0], [1, 1], [1, 0], [0, 1]])))), "placemark 1 'bow'", "not simple")
    _refused(bad("sea.kml", _kml(_placemark("s", _polygon(SQUARE, mode="relativeToSeaFloor", alt=5)))),
             "relativeToSeaFloor")
    _refused(bad("xml.kml", b"<kml><Placemark>"), "invalid XML at line 1")
    _refused(bad("root.kml", b"<gpx/>"), "not a KML document")
    _refused(bad("empty.kml", _kml("")), "holds no zone")
    _refused(bad("zip.kmz", b"PK\x03\x04 not really"), "KMZ")


# ------------------------------------------------------------------ QGC .plan geoFence
def _plan_tree(polygons=(), circles=(), items=()):
    return {"fileType": "Plan", "version": 1, "groundStation": "QGroundControl",
            "geoFence": {"version": 2, "circles": list(circles), "polygons": list(polygons)},
            "mission": {"version": 2, "firmwareType": 12, "vehicleType": 2, "cruiseSpeed": 15, "hoverSpeed": 5,
                        "plannedHomePosition": [47.39, 8.54, 488], "items": list(items)},
            "rallyPoints": {"version": 2, "points": []}}


def test_plan_fence_exclusions_are_zones_and_the_inclusion_is_the_area(tmp_path):
    tree = _plan_tree(
        polygons=[{"inclusion": True, "polygon": [[lat, lon] for lon, lat in SQUARE], "version": 1},
                  {"inclusion": False, "polygon": [[lat, lon] for lon, lat in U_LONLAT[:-1]], "version": 1}],
        circles=[{"circle": {"center": [47.005, 8.505], "radius": 30.0}, "inclusion": False, "version": 1}],
        items=[{"type": "ComplexItem", "complexItemType": "survey"}],  # the fence is read all the same
    )
    zf = read_plan_fence(_write(tmp_path, "drawn.plan", tree))
    (area,) = zf.areas
    poly, circ = zf.zones
    assert len(area.outer_deg) == 4 and _ccw(area.outer_deg)
    assert len(poly.outer_deg) == 8 and poly.where == "geoFence.polygons[1]" and poly.ceiling is None
    assert isinstance(circ, GeoCircle) and circ.radius_m == 30.0


def test_plan_fence_refusals(tmp_path):
    bow = _plan_tree(polygons=[{"inclusion": False, "polygon": [[0, 0], [1, 1], [0, 1], [1, 0]], "version": 1}])
    _refused(_write(tmp_path, "bow.plan", bow), "geoFence.polygons[0]", "not simple")
    _refused(_write(tmp_path, "none.plan", _plan_tree()), "no polygon and no circle")
    broken = _plan_tree(circles=[{"circle": {"center": [47.0], "radius": 5}, "inclusion": False, "version": 1}])
    _refused(_write(tmp_path, "broken.plan", broken), "geoFence.circles[0].circle.center", cls=MissionFormatError)


def test_the_kind_comes_from_the_content_without_a_known_suffix(tmp_path):
    g = _write(tmp_path, "zones.txt", _fc(_feature({"type": "Polygon", "coordinates": [SQUARE]})))
    k = tmp_path / "zones.xml"
    k.write_bytes(_kml(_placemark("a", _polygon(SQUARE))))
    assert len(read_zone_file(g).zones) == 1 and len(read_zone_file(k).zones) == 1
    with pytest.raises(GcsPlannerError, match="unknown zone file kind"):
        read_zone_file(_write(tmp_path, "zones.bin", "hello"))


def test_non_utf8_zone_files_are_refused_naming_the_byte_and_a_geojson_bom_is_read(tmp_path):
    good = {"type": "Feature", "properties": {"ceiling_m": 80},
            "geometry": {"type": "Polygon", "coordinates": [[[8.0, 47.0], [8.001, 47.0], [8.001, 47.001], [8.0, 47.0]]]}}
    bom = tmp_path / "bom.geojson"
    bom.write_bytes(b"\xef\xbb\xbf" + json.dumps(good).encode())
    assert len(read_geojson(bom).zones) == 1
    for name, reader in (("bad.geojson", read_geojson), ("bad.plan", read_plan_fence)):
        p = tmp_path / name
        p.write_bytes(b'{"type": "\xff"}')
        with pytest.raises(ZoneFileError, match=r"not UTF-8 text \(byte 10\)") as exc:
            reader(p)
        assert name in str(exc.value)
