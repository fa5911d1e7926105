"""Write and read nuPlan-style GeoPackage map files with pyogrio (no geopandas needed).

Writing follows docs/data.md: integer ``fid`` columns become the GPKG feature ids, no NULLs in integer
foreign keys, every layer carries the CRS, a ``meta`` table holds ``projectedCoordSystem``. Files are
byte-deterministic (GDAL's ``OGR_CURRENT_DATE`` fixes the timestamps GPKG would otherwise embed).
"""

from __future__ import annotations

import json
import os
from pathlib import Path

import numpy as np
import pyogrio
import shapely
from pyogrio import raw

from prodrive.datatypes.enums import MAP_LOCATIONS, MAP_VERSION
from prodrive.errors import MapError
from prodrive.maps.schema import LAYER_SCHEMAS, META_LAYER, MapLayers

_FIXED_DATE = "2021-01-01T00:00:00.000Z"


def _column_array(rows: list[dict], name: str, kind: str) -> tuple[np.ndarray, np.ndarray | None]:
    values = [r.get(name) for r in rows]
    if kind == "int":
        if any(v is None for v in values):
            raise MapError(f"integer column {name} must not hold NULL")
        return np.asarray(values, dtype=np.int64), None
    if kind == "int?":
        mask = np.array([v is None for v in values], dtype=bool)
        return np.asarray([0 if v is None else v for v in values], dtype=np.int64), mask
    if kind == "float":
        return np.asarray([np.nan if v is None else v for v in values], dtype=np.float64), None
    if kind == "str":
        if any(v is None for v in values):
            raise MapError(f"text column {name} must not hold NULL (use '')")
        return np.asarray(values, dtype=object), None
    raise ValueError(kind)


def write_gpkg(path: str | Path, layers: MapLayers) -> None:
    """Write a map location to ``path`` (overwrites). All layers of :data:`LAYER_SCHEMAS` are written, empty ones
    too.
    """
    path = Path(path)
    path.parent.mkdir(parents=True, exist_ok=True)
    tmp = path.with_name(f".{path.stem}.tmp{path.suffix}")
    if tmp.exists():
        tmp.unlink()
    pyogrio.set_gdal_config_options({"OGR_CURRENT_DATE": _FIXED_DATE})
    raw.write(
        tmp,
        None,
        [np.asarray(["projectedCoordSystem"], dtype=object), np.asarray([layers.crs], dtype=object)],
        ["key", "value"],
        layer=META_LAYER,
        driver="GPKG",
    )
    for name, schema in LAYER_SCHEMAS.items():
        rows = sorted(layers.layers.get(name, []), key=lambda r: int(r["fid"]))
        fids = [int(r["fid"]) for r in rows]
        if len(set(fids)) != len(fids):
            raise MapError(f"{path}: duplicate fid in layer {name}")
        geoms = np.asarray([shapely.to_wkb(r["geometry"]) for r in rows], dtype=object)
        data = [np.asarray(fids, dtype=np.int64)]
        masks: list[np.ndarray | None] = [None]
        for col, kind in schema.columns:
            arr, mask = _column_array(rows, col, kind)
            data.append(arr)
            masks.append(mask)
        raw.write(
            tmp,
            geoms,
            data,
            ["fid"] + [c for c, _ in schema.columns],
            field_mask=masks if any(m is not None for m in masks) else None,
            layer=name,
            driver="GPKG",
            crs=layers.crs,
            geometry_type=schema.geometry_type,
            append=True,
        )
    os.replace(tmp, path)


def read_gpkg(path: str | Path, layer_names: tuple[str, ...] | None = None) -> MapLayers:
    """Read the map layers of one GPKG into :class:`MapLayers` (ids are the GPKG feature ids).

    Raises:
        MapError: the file is missing, lacks ``meta``/a requested layer, or a layer has no CRS.
    """
    path = Path(path)
    if not path.is_file():
        raise MapError(f"map file not found: {path}")
    try:
        available = {str(n) for n, _ in pyogrio.list_layers(path)}
    except Exception as e:
        raise MapError(f"{path}: not a readable GeoPackage ({e})") from None
    if META_LAYER not in available:
        raise MapError(f"{path}: GeoPackage lacks the 'meta' table")
    meta = raw.read(path, layer=META_LAYER, read_geometry=False)
    keys, values = (list(a) for a in meta[3])
    if "projectedCoordSystem" not in keys:
        raise MapError(f"{path}: 'meta' has no projectedCoordSystem row")
    out = MapLayers(crs=str(values[keys.index("projectedCoordSystem")]))
    for name in layer_names or tuple(LAYER_SCHEMAS):
        if name not in available:
            raise MapError(f"{path}: layer '{name}' is missing")
        info, fids, geoms, fields = raw.read(path, layer=name, return_fids=True)
        if info["crs"] is None:
            raise MapError(f"{path}: layer '{name}' has no CRS")
        cols = [str(c) for c in info["fields"]]
        geometries = shapely.from_wkb(geoms) if geoms is not None else [None] * len(fids)
        rows = []
        for i, fid in enumerate(fids):
            row = {"fid": int(fid), "geometry": geometries[i]}
            for c, arr in zip(cols, fields):
                v = arr[i]
                if isinstance(v, float) and np.isnan(v) and c != "speed_limit_mps":
                    v = None
                elif isinstance(v, (np.floating, float)) and c != "speed_limit_mps" and float(v).is_integer():
                    v = int(v)
                elif isinstance(v, np.integer):
                    v = int(v)
                elif isinstance(v, np.floating):
                    v = float(v)
                row[c] = v
            rows.append(row)
        out.layers[name] = rows
    return out


def map_gpkg_path(maps_root: str | Path, location: str, version: str) -> Path:
    return Path(maps_root) / location / version / "map.gpkg"


def write_maps_root(maps_root: str | Path, maps: dict[str, MapLayers], version: str = "9.99.0") -> None:
    """Write ``nuplan-maps-v1.0.json`` and one GPKG per location; all four nuPlan locations get a file.

    A location without content still gets ``meta`` and empty layers, because nuPlan's maps DB opens the
    ``lane_connectors`` layer of every location at construction (docs/data.md).
    """
    maps_root = Path(maps_root)
    unknown = sorted(set(maps) - set(MAP_LOCATIONS))
    if unknown:
        raise MapError(f"unknown map locations {unknown}; nuPlan knows {list(MAP_LOCATIONS)}")
    index = {}
    for loc in MAP_LOCATIONS:
        layers = maps.get(loc) or MapLayers(crs=next(iter(maps.values())).crs if maps else "EPSG:32611")
        write_gpkg(map_gpkg_path(maps_root, loc, version), layers)
        index[loc] = {"version": version, "layers": {}}
    (maps_root / f"{MAP_VERSION}.json").write_text(json.dumps(index, indent=2, sort_keys=True) + "\n")


def read_maps_index(maps_root: str | Path) -> dict[str, str]:
    """Location -> version from ``<maps_root>/nuplan-maps-v1.0.json``."""
    p = Path(maps_root) / f"{MAP_VERSION}.json"
    if not p.is_file():
        raise MapError(f"maps index not found: {p} (set NUPLAN_MAPS_ROOT or --maps-root)")
    try:
        data = json.loads(p.read_text())
        return {loc: str(entry["version"]) for loc, entry in data.items()}
    except Exception as e:
        raise MapError(f"{p}: malformed maps index ({e})") from None
