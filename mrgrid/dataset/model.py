"""The dataset format shared by the offline and online steps (docs/dataset-format.md).

A dataset is a folder holding ``manifest.json`` and the files it names by paths relative
to that folder, never leaving it: per point and view variant a colour cube strip (6S ×
S), a radial depth strip shared by the variants or per variant, and ``mesh.glb``; plus
the site origin (WGS84), grid, encodings (``mrgrid.encodings``), missing points and
provenance. This module holds the types only; ``mrgrid.dataset.io`` reads, writes and
converts them (``read_manifest`` validates through ``mrgrid.dataset.validation``,
``write_manifest`` validates then writes atomically, ``verify_files`` checks the files).
"""

from __future__ import annotations

import functools
from dataclasses import dataclass, field
from datetime import UTC, datetime
from pathlib import Path
from typing import Any

from mrgrid import __version__
from mrgrid.atomic import sha256_file
from mrgrid.dataset.validation import FORMAT_VERSION
from mrgrid.grid import GridSpec

#: The manifest's file name inside a dataset folder.
MANIFEST_FILE = "manifest.json"


def utc_now() -> str:
    """The current time as the manifest writes it: ``2025-05-01T02:30:00Z``."""
    return datetime.now(UTC).strftime("%Y-%m-%dT%H:%M:%SZ")


@dataclass(frozen=True)
class FileRef:
    """A file of the dataset, with the size and digest a reader checks it against."""

    path: str
    """POSIX path relative to the dataset folder (no ``..``, not absolute)."""
    sha256: str
    """Lowercase hex SHA-256 of the file's bytes."""
    bytes: int
    """File size in bytes."""

    @classmethod
    def of(cls, dataset_dir: str | Path, path: str) -> FileRef:
        """The reference of an existing file ``dataset_dir/path`` (size and digest computed)."""
        p = Path(dataset_dir) / path
        return cls(path=path, sha256=sha256_file(p), bytes=p.stat().st_size)

    @classmethod
    def from_dict(cls, d: dict[str, Any]) -> FileRef:
        return cls(path=d["path"], sha256=d["sha256"], bytes=int(d["bytes"]))


@dataclass(frozen=True)
class SiteOrigin:
    """WGS84 geodetic position of the site ENU frame's origin."""

    lat_deg: float
    """Latitude, degrees north."""
    lon_deg: float
    """Longitude, degrees east."""
    height_m: float = 0.0
    """Ellipsoidal height, metres."""


@dataclass(frozen=True)
class Site:
    """Where the dataset is on Earth and the frame its positions use."""

    origin_wgs84: SiteOrigin
    """Origin of the local frame."""
    frame: str = "ENU"
    """Always ``ENU``: +X east, +Y north, +Z up, metres."""


@dataclass(frozen=True, kw_only=True)
class Encoding:
    """How the point files of one kind are stored (see ``mrgrid.encodings``)."""

    encoding: str
    """Encoding name, e.g. ``png-srgb8`` or ``png16-inverse``."""
    params: dict[str, float] = field(default_factory=dict)
    """The encoding's parameters (e.g. ``near_m``); empty when it has none."""


@dataclass(frozen=True, kw_only=True)
class ColourEncoding(Encoding):
    """The colour files' encoding."""

    encoding: str = "png-srgb8"
    """``png-srgb8`` or ``webp-srgb8`` (online), or ``exr-half-linear`` (offline)."""
    colour_space: str = "srgb"
    """``srgb`` for png-srgb8 and webp-srgb8, ``linear-rec709`` for exr-half-linear."""


@dataclass(frozen=True, kw_only=True)
class DepthEncoding(Encoding):
    """The depth files' encoding; depth is radial distance in metres, sky = +inf."""

    encoding: str = "png16-inverse"
    """``exr-float32``, ``png16-inverse``, ``png16-linear``, ``png8-linear``, ``webp-log12`` or
    ``webp-log16`` (the last two format 1.1)."""
    kind: str = "radial"
    """Always ``radial`` (distance along the texel's direction, not z-depth)."""
    units: str = "m"
    """Always metres."""


@dataclass(frozen=True)
class ViewVariant:
    """One set of views the viewer can show, e.g. MR or real-only."""

    name: str
    """Key in each point's ``variants`` (lowercase, e.g. ``mr``)."""
    label: str = ""
    """Human label for a viewer's toggle."""


@dataclass(frozen=True)
class Views:
    """The view variants every point carries."""

    variants: tuple[ViewVariant, ...] = (ViewVariant("mr", "Mixed reality"),)
    """Declared variants, in the order a viewer lists them."""
    default: str = "mr"
    """The variant a viewer shows first."""


@dataclass(frozen=True)
class VariantFiles:
    """One point's files for one variant."""

    colour: FileRef
    """The colour cube strip."""
    depth: FileRef | None = None
    """Own depth strip; None = the point's shared depth."""


@dataclass(frozen=True)
class PointEntry:
    """One grid point that has files."""

    index: int
    """Grid point index ``i + nx*(j + ny*k)``."""
    ijk: tuple[int, int, int]
    """Grid coordinates (redundant with index, for readers)."""
    position: tuple[float, float, float]
    """ENU position in metres (redundant with the grid, for readers)."""
    variants: dict[str, VariantFiles]
    """Files per variant name."""
    depth: FileRef | None = None
    """Depth shared by the variants that have none of their own."""

    def depth_for(self, variant: str) -> FileRef:
        """The depth file that goes with ``variant``'s colour."""
        own = self.variants[variant].depth
        if own is None and self.depth is None:
            raise KeyError(f"point {self.index} has no depth for variant {variant!r}")
        return own if own is not None else self.depth  # type: ignore[return-value]


@dataclass(frozen=True)
class Mesh:
    """The proxy geometry the viewer projects the views onto."""

    file: FileRef
    """Binary glTF file."""
    triangles: int
    """Triangle count."""
    source: str = ""
    """What it was made from, e.g. ``simplify: real + virtual at 1.4 %``."""
    format: str = "glb"
    """Always ``glb``."""
    axes: str = "gltf-y-up"
    """glTF (x, y, z) = ENU (east, up, −north), metres."""


@dataclass(frozen=True)
class StepRecord:
    """One pipeline step that contributed to the dataset."""

    step: str
    """Step name, e.g. ``bake``."""
    options: dict[str, Any] = field(default_factory=dict)
    """The step's options as run."""
    started_utc: str = field(default_factory=utc_now)
    """When it started (ISO 8601 UTC)."""
    seconds: float = 0.0
    """How long it ran."""


@dataclass(frozen=True)
class Provenance:
    """What made the dataset."""

    tool: str = "mrgrid"
    """Producing tool."""
    tool_version: str = __version__
    """Its version."""
    steps: tuple[StepRecord, ...] = ()
    """The steps, in the order they ran."""


@dataclass(frozen=True, kw_only=True)
class Manifest:
    """The content of ``manifest.json``."""

    site: Site
    """Site origin and frame."""
    grid: GridSpec
    """The viewpoint grid."""
    face_size: int
    """Cube face edge S in texels (images are S × 6S)."""
    colour: ColourEncoding = field(default_factory=ColourEncoding)
    """Colour encoding."""
    depth: DepthEncoding = field(default_factory=DepthEncoding)
    """Depth encoding."""
    views: Views = field(default_factory=Views)
    """View variants."""
    points: tuple[PointEntry, ...] = ()
    """Points with files; with ``missing_points`` they cover every grid index once."""
    missing_points: tuple[int, ...] = ()
    """Indices the producer could not make."""
    mesh: Mesh | None = None
    """Proxy mesh, or None."""
    provenance: Provenance = field(default_factory=Provenance)
    """Tool and steps."""
    created_utc: str = field(default_factory=utc_now)
    """When the manifest was written."""
    cube_layout: str = "vertical-strip-gl"
    """Always ``vertical-strip-gl``: faces +X,−X,+Y,−Y,+Z,−Z top to bottom."""
    version: str = FORMAT_VERSION
    """Format version the manifest was read as (written as ``FORMAT_VERSION``)."""

    def point(self, index: int) -> PointEntry | None:
        """The entry of grid point ``index``, or None when it is missing."""
        return self._by_index.get(index)

    @functools.cached_property
    def _by_index(self) -> dict[int, PointEntry]:
        return {p.index: p for p in self.points}


def manifest_path(path: str | Path) -> Path:
    """``path`` itself, or ``path/manifest.json`` when ``path`` is a folder."""
    p = Path(path)
    return p / MANIFEST_FILE if p.is_dir() else p
