#pragma once
// Mesh files. Readers weld nothing and reorder nothing beyond what the format needs (STL stores
// three corners per facet: the STL reader welds exactly coincident corners into shared vertices so
// the mesh is indexed). Every reader throws og::IoError("<path>", "<problem>") on a missing,
// truncated or malformed file.
#include <string>

#include "engine/mesh.h"

namespace og {

Mesh read_stl(const std::string& path);   ///< binary or ASCII STL, detected from the content
Mesh read_ply(const std::string& path);   ///< ASCII and binary (little/big endian) PLY; triangles and polygons (fanned)
Mesh read_obj(const std::string& path);   ///< Wavefront OBJ: v, vn, f (polygons fanned; negative indices)
/// Chooses the reader by the extension (.stl, .ply, .obj), case-insensitive.
Mesh read_mesh(const std::string& path);

/// Binary STL. Facet normals are computed from the triangle corners.
void write_stl(const Mesh& mesh, const std::string& path);
/// glTF 2.0 binary (.glb) through tinygltf: one mesh, positions (mm), normals when present, uint32
/// indices. `name` becomes the node and mesh name.
void write_glb(const Mesh& mesh, const std::string& path, const std::string& name = "mesh");
/// Chooses the writer by the extension (.stl, .glb; .ply written as binary little-endian PLY).
void write_ply(const Mesh& mesh, const std::string& path);
void write_mesh(const Mesh& mesh, const std::string& path);

}  // namespace og
