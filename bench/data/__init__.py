"""Grasp datasets: the ACRONYM reader, manifests/splits, the embedded-dataset builder, the
preparation of ACRONYM downloads and the torch training dataset. See `bench/data/README.md` for the format and the object families."""

from grasp_bench.bench.data.acronym import (
    LABEL_SOURCES,
    DataFileError,
    GraspFile,
    MeshNotFoundError,
    load_mesh,
    parse_acronym_name,
    read_grasp_file,
)
from grasp_bench.bench.data.manifest import (
    ID_CATEGORIES,
    OOD_CATEGORIES,
    SPLITS,
    Manifest,
    acronym_splits,
    build_acronym_manifest,
    default_data_dir,
    load_manifest,
    manifest_hash,
    write_manifest,
)

__all__ = [
    "LABEL_SOURCES",
    "DataFileError",
    "GraspFile",
    "MeshNotFoundError",
    "load_mesh",
    "parse_acronym_name",
    "read_grasp_file",
    "ID_CATEGORIES",
    "OOD_CATEGORIES",
    "SPLITS",
    "Manifest",
    "acronym_splits",
    "build_acronym_manifest",
    "default_data_dir",
    "load_manifest",
    "manifest_hash",
    "write_manifest",
]
