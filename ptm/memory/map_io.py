"""Maps on disk: `<name>.json` (graph, metrics, info) + `<name>.npz` (panoramas, embeddings, own-encoder rows, truth).

No pickle. The JSON records the npz's sha256, so a truncated or altered pair is a clear error.
"""

from __future__ import annotations

from pathlib import Path
from typing import cast

import numpy as np

from ptm.data.observations import Observation
from ptm.io import ArtifactError, read_json, read_npz, sha256_file, write_json_atomic, write_npz_atomic
from ptm.memory.graph import TopoMap
from ptm.sim.geometry import Pose

FORMAT = "ptm-map/1"
OWN_PREFIX = "own_"  # npz keys of the own-encoder rows: own_<network>
EDGE_KINDS = frozenset({"temporal", "shortcut", "merged"})  # what the PTM and SPTM builders write


def save_map(topo: TopoMap, path: str | Path) -> Path:
    """Write `path`.json and `path`.npz; returns the JSON path."""
    path = Path(path)
    vertices = topo.vertices
    arrays = {
        "vertices": np.array(vertices, dtype=np.int64),
        "truth": np.array(
            [[p.x, p.y, p.theta] for p in (topo.observations[v].true_pose for v in vertices)], dtype=np.float64
        ).reshape(-1, 3),
    }
    panoramas = [topo.observations[v].panorama for v in vertices]
    if vertices and all(panorama is not None for panorama in panoramas):
        arrays["panoramas"] = np.stack(cast(list[np.ndarray], panoramas))  # none is None
    embeddings = [topo.observations[v].embedding for v in vertices]
    if vertices and all(embedding is not None for embedding in embeddings):
        arrays["embeddings"] = np.stack(cast(list[np.ndarray], embeddings))  # none is None
    owners = set.intersection(*(set(topo.observations[v].own_embeddings) for v in vertices)) if vertices else set()
    for network in sorted(owners):  # the rows of networks with encoders of their own (`ptm.learn.own_cache`)
        arrays[f"{OWN_PREFIX}{network}"] = np.stack([topo.observations[v].own_embeddings[network] for v in vertices])
    digest = write_npz_atomic(path.with_suffix(".npz"), arrays)
    edges = [
        [u, v, data["relative"].x, data["relative"].y, data["relative"].theta, data["score"], data["kind"]]
        for u, v, data in topo.edges()
    ]
    document = {
        "format": FORMAT,
        "method": topo.method,
        "info": topo.info,
        "vertices": vertices,
        "edges": edges,
        "npz_sha256": digest,
    }
    write_json_atomic(path.with_suffix(".json"), document)
    return path.with_suffix(".json")


def load_map(path: str | Path) -> TopoMap:
    """Read a map written by `save_map`, checking both files belong together."""
    path = Path(path).with_suffix(".json")
    document = read_json(path, "map")
    for key in ("format", "method", "vertices", "edges", "npz_sha256"):
        if key not in document:
            raise ArtifactError(f"{path}: not a ptm map (missing key {key!r})")
    if document["format"] != FORMAT:
        raise ArtifactError(f"{path}: format {document['format']!r}, expected {FORMAT!r}")
    npz = path.with_suffix(".npz")
    if not npz.is_file() or sha256_file(npz) != document["npz_sha256"]:
        raise ArtifactError(f"{npz}: missing, truncated or altered (does not match {path.name})")
    arrays = read_npz(npz, ("vertices", "truth"))
    if arrays["vertices"].tolist() != document["vertices"]:
        raise ArtifactError(f"{path}: vertex list disagrees with {npz.name}")
    if not np.isfinite(arrays["truth"]).all():
        raise ArtifactError(f"{npz}: truth: NaN or infinite poses")
    topo = TopoMap(document["method"], info=document.get("info", {}))
    for index, vertex in enumerate(document["vertices"]):
        panorama = arrays["panoramas"][index] if "panoramas" in arrays else None
        embedding = arrays["embeddings"][index] if "embeddings" in arrays else None
        own = {key[len(OWN_PREFIX) :]: rows[index] for key, rows in arrays.items() if key.startswith(OWN_PREFIX)}
        topo.add_vertex(int(vertex), Observation(panorama, Pose(*arrays["truth"][index]), embedding, own))
    known = set(document["vertices"])
    for number, edge in enumerate(document["edges"]):
        if len(edge) != 7 or edge[0] not in known or edge[1] not in known or edge[0] >= edge[1]:
            raise ArtifactError(
                f"{path}: edges[{number}] = {edge!r} is not [u, v, dx, dy, dtheta, score, kind]"
                " between known vertices u < v"
            )
        u, v, dx, dy, dtheta, score, kind = edge
        numbers = (dx, dy, dtheta, score)
        if (
            not all(
                isinstance(value, (int, float)) and not isinstance(value, bool) and np.isfinite(value)
                for value in numbers
            )
            or not 0.0 <= score <= 1.0
        ):
            raise ArtifactError(
                f"{path}: edges[{number}] = {edge!r}: dx, dy, dtheta must be finite numbers and the "
                "score a number in 0..1"
            )
        if kind not in EDGE_KINDS:
            raise ArtifactError(
                f"{path}: edges[{number}]: unknown edge kind {kind!r} (expected one of {sorted(EDGE_KINDS)})"
            )
        topo.graph.add_edge(u, v, relative=Pose(dx, dy, dtheta), score=float(score), kind=kind)
    return topo
