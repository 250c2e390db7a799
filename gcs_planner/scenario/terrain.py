"""Terrain height fields z_min(x, y) in the scenario's local ENU frame [m above the origin altitude].

Three sources, one protocol (:class:`Terrain`, a vectorized ``height_m(x_m, y_m)``):

- :class:`AnalyticTerrain`: a base height plus a sum of axis-aligned Gaussian hills (paper Fig. 2).
- :class:`GridTerrain`: a regular height grid (rows = y going north, columns = x going east),
  bilinear inside, clamped (constant extension of the edge values) outside.  Loaded from ``.npy``
  or CSV by :func:`load_grid_file`, given inline, or produced from a GeoTIFF DEM by
  :func:`load_geotiff`.
- GeoTIFF DEM (e.g. an SRTM tile, geographic lat/lon, heights AMSL): :func:`load_geotiff`
  resamples it onto a regular ENU grid covering the scenario bounds, going through pymap3d
  (:mod:`gcs_planner.geo`) for the geodesy, and returns a :class:`GridTerrain`.

Every ``height_m`` accepts any two same-shaped arrays (or scalars) and returns float64 of that
shape.  The ``to_dict`` of each terrain is the plain-data ``[terrain]`` table of the scenario TOML
(grid and GeoTIFF terrains serialize as their file reference + parameters).

Only the ``load_*`` functions read files; everything else is pure.
"""

from __future__ import annotations

import math
from dataclasses import dataclass, field
from pathlib import Path
from typing import Any, Mapping, Protocol, runtime_checkable

import numpy as np

from gcs_planner.errors import ConfigError
from gcs_planner.plan import GeoOrigin

#: SRTM's "no data" value; also used when a GeoTIFF carries no GDAL_NODATA tag.
DEFAULT_NODATA = -32768.0

# GeoTIFF tags and keys (GeoTIFF 1.0 spec)
_TAG_PIXEL_SCALE = 33550  # ModelPixelScaleTag: (sx, sy, sz)
_TAG_TIEPOINT = 33922  # ModelTiepointTag: (i, j, k, x, y, z) * n
_TAG_TRANSFORM = 34264  # ModelTransformationTag (not supported)
_TAG_GEOKEYS = 34735  # GeoKeyDirectoryTag
_TAG_GDAL_NODATA = 42113  # GDAL_NODATA (ASCII)
_KEY_MODEL_TYPE = 1024  # GTModelTypeGeoKey: 1 projected, 2 geographic
_KEY_RASTER_TYPE = 1025  # GTRasterTypeGeoKey: 1 PixelIsArea, 2 PixelIsPoint
_MODEL_GEOGRAPHIC = 2
_RASTER_PIXEL_IS_POINT = 2


@runtime_checkable
class Terrain(Protocol):
    """A height field in the local ENU frame."""

    def height_m(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        """Terrain height [m, frame z] at (x_m, y_m) [m]; any same shape in, that shape out."""
        ...

    def to_dict(self) -> dict[str, Any]:
        """The ``[terrain]`` table as plain data."""
        ...


def _check_finite(value: float, name: str) -> float:
    try:
        v = float(value)
    except OverflowError:
        raise ConfigError(f"must be a finite number, got an integer of {len(str(abs(value)))} digits",
                          field=name) from None
    if not math.isfinite(v):
        raise ConfigError(f"must be a finite number, got {value!r}", field=name)
    return v


@dataclass(frozen=True, slots=True, kw_only=True)
class AnalyticTerrain:
    """``base_m + sum_k height_k exp(-(dx^2 / 2 sigma_x^2 + dy^2 / 2 sigma_y^2))``."""

    base_m: float = 0.0  # height of the flat base [m, frame z]
    hills: tuple[tuple[float, float, float, float, float], ...] = ()
    # each hill: (x_m, y_m, height_m, sigma_x_m, sigma_y_m) [m]; height may be negative (a valley)

    def __post_init__(self) -> None:
        object.__setattr__(self, "base_m", _check_finite(self.base_m, "base_m"))
        hills = []
        for i, h in enumerate(self.hills):
            if len(h) != 5:
                raise ConfigError(
                    f"a hill is [x_m, y_m, height_m, sigma_x_m, sigma_y_m], got {len(h)} values",
                    field=f"hills[{i}]",
                )
            vals = tuple(_check_finite(v, f"hills[{i}]") for v in h)
            if vals[3] <= 0 or vals[4] <= 0:
                raise ConfigError("sigma_x_m and sigma_y_m must be > 0", field=f"hills[{i}]")
            hills.append(vals)
        object.__setattr__(self, "hills", tuple(hills))

    def hills_array(self) -> np.ndarray:
        """(K, 5) hills: x_m, y_m, height_m, sigma_x_m, sigma_y_m."""
        return np.asarray(self.hills, dtype=float).reshape(-1, 5)

    def height_m(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        x = np.asarray(x_m, dtype=float)
        y = np.asarray(y_m, dtype=float)
        x, y = np.broadcast_arrays(x, y)
        h = self.hills_array()
        if h.shape[0] == 0:
            return np.full(x.shape, self.base_m)
        dx = (x[..., None] - h[:, 0]) / h[:, 3]
        dy = (y[..., None] - h[:, 1]) / h[:, 4]
        return self.base_m + np.sum(h[:, 2] * np.exp(-0.5 * (dx * dx + dy * dy)), axis=-1)

    def height_grid_m(self, xs_m: np.ndarray, ys_m: np.ndarray) -> np.ndarray:
        """Heights on the grid ``xs_m (nx,) x ys_m (ny,)``: ``(ny, nx)``, row j at ys_m[j].

        Gaussian hills are separable, ``exp(-(dx^2 + dy^2) / 2) = exp(-dx^2 / 2) exp(-dy^2 / 2)``,
        so the grid is one ``(ny, K) @ (K, nx)`` product: the same heights as
        :meth:`height_m` on a meshgrid to rounding, about 100x faster for a 513 x 513 grid."""
        xs = np.asarray(xs_m, dtype=float).reshape(-1)
        ys = np.asarray(ys_m, dtype=float).reshape(-1)
        h = self.hills_array()
        if h.shape[0] == 0:
            return np.full((ys.size, xs.size), self.base_m)
        ex = np.exp(-0.5 * ((xs[:, None] - h[:, 0]) / h[:, 3]) ** 2)  # (nx, K)
        ey = np.exp(-0.5 * ((ys[:, None] - h[:, 1]) / h[:, 4]) ** 2)  # (ny, K)
        return self.base_m + (ey * h[:, 2]) @ ex.T

    def to_dict(self) -> dict[str, Any]:
        return {"kind": "analytic", "base_m": self.base_m, "hills": [list(h) for h in self.hills]}


@dataclass(frozen=True, slots=True, kw_only=True, eq=False)
class GridTerrain:
    """Regular grid of heights: ``heights_m[j, i]`` is the height at (x0_m + i cell_m, y0_m + j cell_m).

    Rows go north (row 0 is the southern edge), columns go east.  Bilinear interpolation between
    the four surrounding nodes; outside the grid the edge value is held (clamped).
    """

    heights_m: np.ndarray  # (ny, nx) heights [m, frame z], ny, nx >= 2, finite
    x0_m: float = 0.0  # x of column 0 [m]
    y0_m: float = 0.0  # y of row 0 [m]
    cell_m: float = 1.0  # node spacing in x and y [m]
    spec: Mapping[str, Any] | None = field(default=None)
    # how the grid was loaded (the [terrain] table with the file resolved to an absolute path);
    # None for an in-memory grid, which then serializes its heights inline

    def __post_init__(self) -> None:
        h = np.array(self.heights_m, dtype=float)
        if h.ndim != 2 or h.shape[0] < 2 or h.shape[1] < 2:
            raise ConfigError(f"a height grid must be 2-D and at least 2 x 2, got shape {h.shape}",
                              field="heights_m")
        if not np.all(np.isfinite(h)):
            raise ConfigError("height grid values must be finite", field="heights_m")
        h.setflags(write=False)
        object.__setattr__(self, "heights_m", h)
        object.__setattr__(self, "x0_m", _check_finite(self.x0_m, "x0_m"))
        object.__setattr__(self, "y0_m", _check_finite(self.y0_m, "y0_m"))
        if not float(self.cell_m) > 0:
            raise ConfigError(f"must be > 0, got {self.cell_m!r}", field="cell_m")
        object.__setattr__(self, "cell_m", float(self.cell_m))
        if self.spec is not None:
            object.__setattr__(self, "spec", dict(self.spec))

    @property
    def x_max_m(self) -> float:
        return self.x0_m + (self.heights_m.shape[1] - 1) * self.cell_m

    @property
    def y_max_m(self) -> float:
        return self.y0_m + (self.heights_m.shape[0] - 1) * self.cell_m

    def height_m(self, x_m: np.ndarray, y_m: np.ndarray) -> np.ndarray:
        x, y = np.broadcast_arrays(np.asarray(x_m, dtype=float), np.asarray(y_m, dtype=float))
        return _bilinear(self.heights_m, (x - self.x0_m) / self.cell_m, (y - self.y0_m) / self.cell_m)

    def to_dict(self) -> dict[str, Any]:
        if self.spec is not None:
            return dict(self.spec)
        return {
            "kind": "grid",
            "heights_m": self.heights_m.tolist(),
            "x0_m": self.x0_m,
            "y0_m": self.y0_m,
            "cell_m": self.cell_m,
        }

    def __eq__(self, other: object) -> bool:
        if not isinstance(other, GridTerrain):
            return NotImplemented
        return (
            self.spec == other.spec
            and (self.x0_m, self.y0_m, self.cell_m) == (other.x0_m, other.y0_m, other.cell_m)
            and self.heights_m.shape == other.heights_m.shape
            and bool(np.array_equal(self.heights_m, other.heights_m))
        )

    def __hash__(self) -> int:
        return hash((self.x0_m, self.y0_m, self.cell_m, self.heights_m.shape, self.heights_m.tobytes()))


def _bilinear(grid: np.ndarray, fi: np.ndarray, fj: np.ndarray) -> np.ndarray:
    """Bilinear sample of ``grid`` (ny, nx) at fractional column ``fi`` and row ``fj``, clamped."""
    ny, nx = grid.shape
    fi = np.clip(fi, 0.0, nx - 1.0)
    fj = np.clip(fj, 0.0, ny - 1.0)
    i0 = np.minimum(np.floor(fi).astype(np.intp), nx - 2)
    j0 = np.minimum(np.floor(fj).astype(np.intp), ny - 2)
    u = fi - i0
    v = fj - j0
    g00 = grid[j0, i0]
    g01 = grid[j0, i0 + 1]
    g10 = grid[j0 + 1, i0]
    g11 = grid[j0 + 1, i0 + 1]
    return (g00 * (1 - u) + g01 * u) * (1 - v) + (g10 * (1 - u) + g11 * u) * v


# --------------------------------------------------------------------------- file loaders


def load_grid_file(path: str | Path, *, source: str | None = None, field_name: str = "terrain.file") -> np.ndarray:
    """(ny, nx) float64 heights from a ``.npy`` file or a CSV (comma or whitespace separated).

    Row 0 of the file is the southern edge (row index grows north), as :class:`GridTerrain` reads it.
    """
    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"terrain file not found: {p}", source=source, field=field_name)
    try:
        if p.suffix.lower() == ".npy":
            arr = np.load(p, allow_pickle=False)
        else:
            text = p.read_text(encoding="utf-8")
            delim = "," if "," in text else None
            arr = np.loadtxt(p, delimiter=delim, dtype=float, ndmin=2, comments="#")
    except (OSError, ValueError) as exc:
        raise ConfigError(f"cannot read terrain grid {p}: {exc}", source=source, field=field_name) from None
    arr = np.asarray(arr, dtype=float)
    if arr.ndim != 2:
        raise ConfigError(f"terrain grid {p} must be 2-D, got shape {arr.shape}", source=source, field=field_name)
    return arr


@dataclass(frozen=True, slots=True, kw_only=True)
class GeoTiffDem:
    """A geographic DEM as read from a GeoTIFF: node (row, col) is at (lat0 - row dlat, lon0 + col dlon)."""

    heights_amsl_m: np.ndarray  # (rows, cols) [m AMSL]; NaN where the file has no data
    lat0_deg: float  # latitude of row 0's pixel centre [deg]
    lon0_deg: float  # longitude of column 0's pixel centre [deg]
    dlat_deg: float  # row spacing (southward) [deg], > 0
    dlon_deg: float  # column spacing (eastward) [deg], > 0


def read_geotiff_dem(path: str | Path, *, source: str | None = None, field_name: str = "terrain.file") -> GeoTiffDem:
    """Read a single-band geographic (lat/lon) GeoTIFF DEM with ModelPixelScale + ModelTiepoint.

    PixelIsArea (the default) places the tie point at the pixel's corner, PixelIsPoint at its
    centre.  The GDAL_NODATA tag (else -32768) marks missing samples, returned as NaN.
    """
    import tifffile

    p = Path(path)
    if not p.is_file():
        raise ConfigError(f"terrain file not found: {p}", source=source, field=field_name)

    def bad(msg: str) -> ConfigError:
        return ConfigError(f"GeoTIFF {p}: {msg}", source=source, field=field_name)

    try:
        with tifffile.TiffFile(p) as tif:
            page = tif.pages[0]
            data = page.asarray()
            tags = {t.code: t.value for t in page.tags.values()}
    except Exception as exc:  # tifffile raises several types for corrupt files
        raise bad(f"cannot read: {exc}") from None
    if data.ndim == 3 and 1 in data.shape:
        data = data.reshape([s for s in data.shape if s != 1])
    if data.ndim != 2:
        raise bad(f"expected a single-band raster, got shape {data.shape}")
    if _TAG_PIXEL_SCALE not in tags or _TAG_TIEPOINT not in tags:
        if _TAG_TRANSFORM in tags:
            raise bad("ModelTransformationTag is not supported; need ModelPixelScale + ModelTiepoint")
        raise bad("missing ModelPixelScaleTag / ModelTiepointTag: not a georeferenced GeoTIFF")
    scale = [float(v) for v in tags[_TAG_PIXEL_SCALE]]
    tie = [float(v) for v in tags[_TAG_TIEPOINT]]
    if len(scale) < 2 or len(tie) < 6 or scale[0] <= 0 or scale[1] <= 0:
        raise bad(f"malformed pixel scale {scale} or tie point {tie}")
    geokeys = _parse_geokeys(tags.get(_TAG_GEOKEYS))
    model = geokeys.get(_KEY_MODEL_TYPE, _MODEL_GEOGRAPHIC)
    if model != _MODEL_GEOGRAPHIC:
        raise bad(f"only geographic (lat/lon) DEMs are supported, GTModelTypeGeoKey = {model}")
    pixel_is_point = geokeys.get(_KEY_RASTER_TYPE, 1) == _RASTER_PIXEL_IS_POINT
    ti, tj, _, tx, ty, _ = tie[:6]
    half = 0.0 if pixel_is_point else 0.5
    # geographic coords of pixel (col, row) centre: lon = tx + (col + half - ti) sx, lat = ty - (row + half - tj) sy
    lon0 = tx + (half - ti) * scale[0]
    lat0 = ty - (half - tj) * scale[1]
    nodata = DEFAULT_NODATA
    if _TAG_GDAL_NODATA in tags:
        try:
            nodata = float(str(tags[_TAG_GDAL_NODATA]).strip().strip("\x00"))
        except ValueError:
            raise bad(f"unreadable GDAL_NODATA {tags[_TAG_GDAL_NODATA]!r}") from None
    h = data.astype(float)
    h[(h == nodata) | ~np.isfinite(h)] = np.nan
    return GeoTiffDem(heights_amsl_m=h, lat0_deg=lat0, lon0_deg=lon0, dlat_deg=scale[1], dlon_deg=scale[0])


def _parse_geokeys(value: Any) -> dict[int, int]:
    """GeoKeyDirectory -> {key id: short value} (only keys stored inline, which is all we need)."""
    if value is None:
        return {}
    v = [int(x) for x in value]
    if len(v) < 4:
        return {}
    out: dict[int, int] = {}
    for k in range(v[3]):
        key, loc, _count, off = v[4 + 4 * k: 8 + 4 * k]
        if loc == 0:
            out[key] = off
    return out


def _fill_nodata(h: np.ndarray) -> np.ndarray:
    """Replace NaN by the nearest valid sample (scipy's exact Euclidean distance transform)."""
    bad = np.isnan(h)
    if not bad.any():
        return h
    if bad.all():
        raise ValueError("the DEM has no valid samples")
    from scipy import ndimage

    idx = ndimage.distance_transform_edt(bad, return_distances=False, return_indices=True)
    return h[tuple(idx)]


def dem_height_amsl_m(dem: GeoTiffDem, lat_deg: float, lon_deg: float) -> float:
    """The DEM's ground height AMSL [m] at one point (bilinear, no-data filled from the nearest
    sample); ValueError when the point is outside the tile."""
    fi = (lon_deg - dem.lon0_deg) / dem.dlon_deg
    fj = (dem.lat0_deg - lat_deg) / dem.dlat_deg
    rows, cols = dem.heights_amsl_m.shape
    if not (-0.5 <= fi <= cols - 0.5 and -0.5 <= fj <= rows - 0.5):
        raise ValueError(f"({lat_deg:.6f}, {lon_deg:.6f}) is outside the DEM (lat "
                         f"{dem.lat0_deg - (rows - 1) * dem.dlat_deg:.6f}..{dem.lat0_deg:.6f}, lon "
                         f"{dem.lon0_deg:.6f}..{dem.lon0_deg + (cols - 1) * dem.dlon_deg:.6f} deg)")
    return float(_bilinear(_fill_nodata(dem.heights_amsl_m), np.asarray(fi), np.asarray(fj)))


def dem_to_enu_grid(
    dem: GeoTiffDem,
    origin: GeoOrigin,
    *,
    x_min_m: float,
    x_max_m: float,
    y_min_m: float,
    y_max_m: float,
    resolution_m: float,
) -> tuple[np.ndarray, float, float, float]:
    """Resample ``dem`` onto a regular ENU grid covering [x_min, x_max] x [y_min, y_max].

    For each ENU node (x, y, 0): pymap3d gives (lat, lon); the DEM is sampled bilinearly there
    (no-data holes filled from the nearest valid sample, clamped outside the tile); the surface
    point (lat, lon, h_amsl) is converted back to ENU and its up component is the frame height
    (this is h_amsl - origin.alt_m: the Plan frame's z convention, see gcs_planner.geo).

    Returns (heights_m (ny, nx), x0_m, y0_m, cell_m).
    """
    from gcs_planner.geo import enu_to_geodetic, geodetic_to_enu

    nx = max(2, int(math.ceil((x_max_m - x_min_m) / resolution_m)) + 1)
    ny = max(2, int(math.ceil((y_max_m - y_min_m) / resolution_m)) + 1)
    xs = x_min_m + resolution_m * np.arange(nx)
    ys = y_min_m + resolution_m * np.arange(ny)
    gx, gy = np.meshgrid(xs, ys)  # (ny, nx)
    geo = enu_to_geodetic(np.stack([gx, gy, np.zeros_like(gx)], axis=-1), origin)
    lat, lon = geo[..., 0], geo[..., 1]
    fi = (lon - dem.lon0_deg) / dem.dlon_deg
    fj = (dem.lat0_deg - lat) / dem.dlat_deg
    rows, cols = dem.heights_amsl_m.shape
    # half a pixel of slack: a PixelIsArea tile covers [-0.5, n - 0.5] in pixel-centre units
    if fi.min() < -0.5 or fi.max() > cols - 0.5 or fj.min() < -0.5 or fj.max() > rows - 0.5:
        raise ValueError(
            "the scenario bounds extend beyond the DEM (lat "
            f"{dem.lat0_deg - (rows - 1) * dem.dlat_deg:.6f}..{dem.lat0_deg:.6f}, lon "
            f"{dem.lon0_deg:.6f}..{dem.lon0_deg + (cols - 1) * dem.dlon_deg:.6f} deg)"
        )
    filled = _fill_nodata(dem.heights_amsl_m)
    h_amsl = _bilinear(filled, fi, fj)
    up = geodetic_to_enu(np.stack([lat, lon, h_amsl], axis=-1), origin)[..., 2]
    return up, float(x_min_m), float(y_min_m), float(resolution_m)


def load_geotiff(
    path: str | Path,
    origin: GeoOrigin,
    *,
    x_min_m: float,
    x_max_m: float,
    y_min_m: float,
    y_max_m: float,
    resolution_m: float,
    spec: Mapping[str, Any] | None = None,
    source: str | None = None,
    field_name: str = "terrain.file",
) -> GridTerrain:
    """Read a GeoTIFF DEM and resample it onto the ENU grid of a scenario (see :func:`dem_to_enu_grid`)."""
    dem = read_geotiff_dem(path, source=source, field_name=field_name)
    try:
        h, x0, y0, cell = dem_to_enu_grid(
            dem, origin, x_min_m=x_min_m, x_max_m=x_max_m, y_min_m=y_min_m, y_max_m=y_max_m,
            resolution_m=resolution_m,
        )
    except ValueError as exc:
        raise ConfigError(f"GeoTIFF {path}: {exc}", source=source, field=field_name) from None
    return GridTerrain(heights_m=h, x0_m=x0, y0_m=y0, cell_m=cell, spec=spec)
