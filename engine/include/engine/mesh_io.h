#pragma once
// Mesh files. Readers weld nothing and reorder nothing beyond what the format needs (STL stores
// three corners per facet: the STL reader welds exactly coincident corners into shared vertices so
// the mesh is indexed). Every reader throws og::IoError("<path>", "<problem>") on a missing,
// truncated or malformed file (bad numbers, non-finite coordinates, indices out of range, counts
// that the file size cannot hold).
//
// Writers build the whole file in memory, write it to a temporary file in the target's folder,
// fsync it and rename it over the target: an existing file is replaced whole or left as it was.
// A file that cannot be written throws og::IoError naming the path; a mesh with out-of-range
// indices or a normals array of the wrong size throws og::ArgumentError.
#include <string>

#include "engine/mesh.h"

namespace og {

Mesh read_stl(const std::string& path);   ///< binary or ASCII STL, detected from the content
/// ASCII and binary (little/big endian) PLY; triangles and polygons (fanned). Vertex x, y, z and
/// optional nx, ny, nz; face vertex_indices (or vertex_index); other elements and properties skipped.
Mesh read_ply(const std::string& path);
/// Wavefront OBJ: v, vn, f (polygons fanned; negative indices). Normals are kept only when every
/// vertex gets exactly one normal from the faces that use it; otherwise the mesh has none.
Mesh read_obj(const std::string& path);
/// glTF 2.0 binary (.glb) through tinygltf: every triangle primitive of the default scene (else of
/// every root node), each node's transform applied, merged into one mesh; glTF's metres become mm
/// (x 1000), so a file from write_glb reads back in its own mm. Normals are kept when every
/// primitive has them. Throws og::IoError(path, ...) on a malformed file or unsupported data.
Mesh read_glb(const std::string& path);
/// Chooses the reader by the extension (.stl, .ply, .obj, .glb), case-insensitive; any other extension
/// throws og::ArgumentError naming it.
Mesh read_mesh(const std::string& path);

/// Binary STL. Facet normals are computed from the triangle corners.
void write_stl(const Mesh& mesh, const std::string& path);
/// glTF 2.0 binary (.glb) through tinygltf: one buffer, one mesh, positions (mm, with accessor
/// min/max), normals when present, uint32 indices. `name` becomes the node and mesh name.
/// glTF is in metres by spec: the vertex data stay in mm and the node carries a scale of 0.001, so
/// viewers show metres (asset.extras records the units). An empty mesh gives a node without a mesh.
void write_glb(const Mesh& mesh, const std::string& path, const std::string& name = "mesh");
/// Binary little-endian PLY: float x, y, z (and nx, ny, nz when the mesh has normals), faces as
/// uchar-counted uint lists.
void write_ply(const Mesh& mesh, const std::string& path);
/// Chooses the writer by the extension (.stl, .ply, .glb), case-insensitive; .glb nodes are named
/// after the file's stem. Any other extension throws og::ArgumentError naming it.
void write_mesh(const Mesh& mesh, const std::string& path);

}  // namespace og
