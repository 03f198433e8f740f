"""The dataset format shared by the offline and online steps (docs/dataset-format.md).

``model`` holds the types (``Manifest`` and its parts), ``schema`` the JSON Schema and
the ``Issue`` / ``ManifestError`` of a failed check, ``validation`` the checks beyond the
schema, ``io`` reading, writing and converting a manifest and verifying the files it
names, ``check`` what ``mrgrid validate`` runs. Each imports only those before it in that
list; this package re-exports their public names.
"""

from mrgrid.dataset.check import DatasetCheck, check_dataset, manifest_summary
from mrgrid.dataset.io import (
    file_problem,
    load_json,
    manifest_file_refs,
    manifest_from_dict,
    manifest_to_dict,
    parse_manifest,
    read_manifest,
    verify_files,
    write_manifest,
)
from mrgrid.dataset.model import (
    MANIFEST_FILE,
    ColourEncoding,
    DepthEncoding,
    Encoding,
    FileRef,
    Manifest,
    Mesh,
    PointEntry,
    Provenance,
    Site,
    SiteOrigin,
    StepRecord,
    VariantFiles,
    Views,
    ViewVariant,
    manifest_path,
    utc_now,
)
from mrgrid.dataset.schema import Issue, ManifestError
from mrgrid.dataset.validation import FORMAT_NAME, FORMAT_VERSION, validate_manifest

__all__ = [
    "FORMAT_NAME", "FORMAT_VERSION", "MANIFEST_FILE", "ColourEncoding", "DatasetCheck", "DepthEncoding",
    "Encoding", "FileRef", "Issue", "Manifest", "ManifestError", "Mesh", "PointEntry", "Provenance", "Site",
    "SiteOrigin", "StepRecord", "VariantFiles", "ViewVariant", "Views", "check_dataset", "file_problem", "load_json",
    "manifest_file_refs", "manifest_from_dict", "manifest_path", "manifest_summary", "manifest_to_dict",
    "parse_manifest", "read_manifest", "utc_now", "validate_manifest", "verify_files", "write_manifest",
]
