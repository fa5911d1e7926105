"""nuPlan GeoPackage maps: schema, reader/writer, the map API with spatial queries, and the BEV raster."""

from prodrive.maps.api import MapAPI as MapAPI
from prodrive.maps.api import load_map_api as load_map_api
from prodrive.maps.schema import LAYER_SCHEMAS as LAYER_SCHEMAS
from prodrive.maps.schema import MapLayers as MapLayers
from prodrive.maps.schema import SemanticMapLayer as SemanticMapLayer
