"""File formats a mapping run's result is offered in (besides the semantic-map JSON itself).

Each writer takes the exported documents (the semantic map, the corrected trajectory, the occupancy grid) and
returns bytes; none reads the mapper. :data:`FORMATS` is the one list of formats (the REST ``?format=`` values).
"""

from __future__ import annotations

from typing import Final, Literal, get_args

MapFormat = Literal["semantic-map", "geojson", "tum", "occupancy", "spark-dsg"]

#: ``?format=`` value -> (media type, file name suffix); ``semantic-map`` is the contract's document unchanged.
FORMATS: Final[dict[str, tuple[str, str]]] = {
    "semantic-map": ("application/json", ".json"),
    "geojson": ("application/geo+json", ".geojson"),
    "tum": ("text/plain; charset=utf-8", ".tum"),
    "occupancy": ("application/gzip", ".tar.gz"),
    "spark-dsg": ("application/json", ".dsg.json"),
}
assert tuple(FORMATS) == get_args(MapFormat)
