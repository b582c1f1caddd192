// og::Picker over Embree 3.
//
// Layout: one RTCDevice per Picker. Each object owns an RTCScene holding one triangle geometry
// (geometry ID 0) whose vertex and index buffers Embree allocates (rtcSetNewGeometryBuffer pads the
// vertex buffer so the last vertex can be read with a 16-byte load) and we fill by copying the
// mesh. The top-level scene holds one RTC_GEOMETRY_TYPE_INSTANCE per object, attached with the
// object's id as its geometry ID, so a hit's instID[0] is the object id directly. Moving an object
// sets the instance transform and re-commits the instance; the top-level scene (a handful of
// instances, built with low quality) is re-committed lazily before the next pick. The object's own
// BVH is never rebuilt for a transform or visibility change, only for update_mesh().
//
// Hit conversion. Embree returns, for a hit inside an instance, tfar in the units of the world
// ray (the ray is transformed into the object frame without renormalising its direction, so t is
// the same in both frames) and the geometric normal Ng *in the object frame of the instanced
// geometry*, unnormalised (rtcIntersect1(3): "unnormalized geometry normal in object space").
// The world normal is therefore n_world = A^-T * Ng, with A the linear part of T_world_object
// (for a rigid transform A^-T = A; the inverse transpose also handles scale). Embree's triangle
// Ng is (v2 - v0) x (v0 - v1) = (v1 - v0) x (v2 - v0), the right-hand normal of the triangle, so
// for og::Mesh (counter-clockwise seen from outside) it is the outward normal; it is used as it
// is, never flipped towards the ray. The tests check both the transform (a rotated instance) and
// the sign (against each triangle's own cross product and closed-form spheres).
#include "engine/picking.h"

#include <embree3/rtcore.h>

#include <algorithm>
#include <cmath>
#include <cstring>
#include <limits>
#include <mutex>
#include <stdexcept>
#include <string>

#include "engine/error.h"
#include "engine/parallel.h"

namespace og {

namespace {

const char* error_name(RTCError e) {
  switch (e) {
    case RTC_ERROR_NONE: return "no error";
    case RTC_ERROR_UNKNOWN: return "unknown error";
    case RTC_ERROR_INVALID_ARGUMENT: return "invalid argument";
    case RTC_ERROR_INVALID_OPERATION: return "invalid operation";
    case RTC_ERROR_OUT_OF_MEMORY: return "out of memory";
    case RTC_ERROR_UNSUPPORTED_CPU: return "unsupported CPU";
    case RTC_ERROR_CANCELLED: return "cancelled";
  }
  return "unknown error";
}

struct Object {
  RTCScene scene = nullptr;        ///< the mesh's own BVH
  RTCGeometry mesh = nullptr;      ///< triangle geometry inside `scene`; null for an empty mesh
  RTCGeometry instance = nullptr;  ///< instance of `scene` in the top-level scene
  Eigen::Matrix3f normal_matrix = Eigen::Matrix3f::Identity();  ///< A^-T of T_world_object
  bool visible = true;
  bool empty = true;
};

}  // namespace

struct Picker::Impl {
  RTCDevice device = nullptr;
  RTCScene top = nullptr;
  std::vector<Object> objects;  ///< indexed by id; a removed object has a null scene
  bool top_dirty = true;

  std::mutex error_mutex;
  std::string last_error_message;  ///< from the error callback, any thread

  Impl() {
    device = rtcNewDevice(nullptr);
    if (device == nullptr) {
      const RTCError e = rtcGetDeviceError(nullptr);
      throw std::runtime_error(std::string("picking: cannot create the Embree device: ") + error_name(e));
    }
    rtcSetDeviceErrorFunction(device, &Impl::on_error, this);
    top = rtcNewScene(device);
    check("creating the top-level scene");
    // A few instances: a fast, low-quality build keeps transform updates cheap.
    rtcSetSceneBuildQuality(top, RTC_BUILD_QUALITY_LOW);
    rtcSetSceneFlags(top, RTC_SCENE_FLAG_DYNAMIC);
    check("configuring the top-level scene");
  }

  ~Impl() {
    for (Object& o : objects) release(o);
    if (top) rtcReleaseScene(top);
    if (device) rtcReleaseDevice(device);
  }

  Impl(const Impl&) = delete;
  Impl& operator=(const Impl&) = delete;

  static void on_error(void* user, RTCError code, const char* str) {
    auto* self = static_cast<Impl*>(user);
    std::lock_guard<std::mutex> lock(self->error_mutex);
    self->last_error_message = std::string(error_name(code)) + (str ? std::string(": ") + str : std::string());
  }

  /// Throws if Embree recorded an error since the last check: ArgumentError for an invalid
  /// argument, std::runtime_error otherwise. `what` says what the picker was doing.
  void check(const char* what) {
    const RTCError e = rtcGetDeviceError(device);
    if (e == RTC_ERROR_NONE) return;
    std::string message;
    {
      std::lock_guard<std::mutex> lock(error_mutex);
      message.swap(last_error_message);
    }
    if (message.empty()) message = error_name(e);
    const std::string full = std::string("picking: Embree failed while ") + what + ": " + message;
    if (e == RTC_ERROR_INVALID_ARGUMENT) throw ArgumentError(full);
    throw std::runtime_error(full);
  }

  static void release(Object& o) {
    if (o.instance) rtcReleaseGeometry(o.instance);
    if (o.mesh) rtcReleaseGeometry(o.mesh);
    if (o.scene) rtcReleaseScene(o.scene);
    o = Object{};
  }

  Object& object(int id, const char* op) {
    if (id < 0 || size_t(id) >= objects.size() || objects[size_t(id)].scene == nullptr)
      throw ArgumentError(std::string("picking: ") + op + ": no object with id " + std::to_string(id));
    return objects[size_t(id)];
  }

  static void validate(const Mesh& mesh) {
    const size_t nv = mesh.positions_mm.size();
    if (nv > size_t(std::numeric_limits<uint32_t>::max()))
      throw ArgumentError("picking: mesh has too many vertices (" + std::to_string(nv) + ")");
    if (mesh.triangles.size() > size_t(std::numeric_limits<uint32_t>::max()))
      throw ArgumentError("picking: mesh has too many triangles (" + std::to_string(mesh.triangles.size()) + ")");
    for (size_t t = 0; t < mesh.triangles.size(); ++t)
      for (uint32_t i : mesh.triangles[t])
        if (i >= nv)
          throw ArgumentError("picking: triangle " + std::to_string(t) + " uses vertex " + std::to_string(i) +
                              " of a mesh with " + std::to_string(nv) + " vertices");
  }

  /// Builds (and commits) the triangle geometry of `mesh` inside `o.scene`; replaces any old one.
  void build_mesh(Object& o, const Mesh& mesh) {
    validate(mesh);
    if (o.mesh) {
      rtcDetachGeometry(o.scene, 0);
      rtcReleaseGeometry(o.mesh);
      o.mesh = nullptr;
    }
    o.empty = mesh.triangles.empty();
    if (!o.empty) {
      RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
      check("creating a triangle geometry");
      const size_t nv = mesh.positions_mm.size(), nt = mesh.triangles.size();
      // Embree over-allocates vertex buffers so the last vertex can be read with a 16-byte load.
      auto* v = static_cast<float*>(
          rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), nv));
      auto* ix = static_cast<uint32_t*>(
          rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t), nt));
      if (v == nullptr || ix == nullptr) {
        rtcReleaseGeometry(g);
        check("allocating mesh buffers");
        throw std::runtime_error("picking: Embree could not allocate mesh buffers");
      }
      for (size_t i = 0; i < nv; ++i) std::memcpy(v + 3 * i, mesh.positions_mm[i].data(), 3 * sizeof(float));
      static_assert(sizeof(std::array<uint32_t, 3>) == 3 * sizeof(uint32_t));
      std::memcpy(ix, mesh.triangles.data(), nt * 3 * sizeof(uint32_t));
      rtcCommitGeometry(g);
      rtcAttachGeometryByID(o.scene, g, 0);
      o.mesh = g;
    }
    rtcCommitScene(o.scene);
    check("building the mesh's acceleration structure");
    // The instance caches the instanced scene's bounds: re-commit it, then the top level.
    rtcCommitGeometry(o.instance);
    apply_visibility(o);
    top_dirty = true;
    check("updating the object's instance");
  }

  void apply_visibility(Object& o) {
    if (o.visible && !o.empty)
      rtcEnableGeometry(o.instance);
    else
      rtcDisableGeometry(o.instance);
    top_dirty = true;
  }

  void commit() {
    if (!top_dirty) return;
    rtcCommitScene(top);
    check("building the top-level scene");
    top_dirty = false;
  }

  /// One ray, assuming a committed scene (safe to call from several threads at once).
  std::optional<PickHit> intersect(const Ray& ray, float max_distance_mm) const {
    // Distances are in mm along a unit direction: normalise (skipped when already unit).
    const float len2 = ray.direction.squaredNorm();
    if (!ray.origin_mm.allFinite() || !(len2 > 0.0f) || !std::isfinite(len2))
      throw ArgumentError("picking: a ray needs a finite origin and a finite, non-zero direction");
    if (!(max_distance_mm >= 0.0f))
      throw ArgumentError("picking: max distance must be >= 0, got " + std::to_string(max_distance_mm));
    const Eigen::Vector3f dir = std::abs(len2 - 1.0f) < 1e-6f ? ray.direction : Eigen::Vector3f(ray.direction / std::sqrt(len2));

    RTCIntersectContext context;
    rtcInitIntersectContext(&context);
    RTCRayHit rh;
    rh.ray.org_x = ray.origin_mm.x();
    rh.ray.org_y = ray.origin_mm.y();
    rh.ray.org_z = ray.origin_mm.z();
    rh.ray.tnear = 0.0f;
    rh.ray.dir_x = dir.x();
    rh.ray.dir_y = dir.y();
    rh.ray.dir_z = dir.z();
    rh.ray.time = 0.0f;
    rh.ray.tfar = std::min(max_distance_mm, std::numeric_limits<float>::infinity());
    rh.ray.mask = std::numeric_limits<unsigned>::max();
    rh.ray.id = 0;
    rh.ray.flags = 0;
    rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
    rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
    rtcIntersect1(top, &context, &rh);
    if (rh.hit.geomID == RTC_INVALID_GEOMETRY_ID || rh.hit.instID[0] == RTC_INVALID_GEOMETRY_ID) return std::nullopt;

    PickHit hit;
    hit.object = int(rh.hit.instID[0]);
    hit.triangle = rh.hit.primID;
    hit.distance_mm = rh.ray.tfar;
    hit.point_mm = ray.origin_mm + rh.ray.tfar * dir;
    hit.barycentric = Eigen::Vector2f(rh.hit.u, rh.hit.v);
    // Ng is the right-hand (outward) normal in the object frame, unnormalised (file comment).
    const Eigen::Vector3f ng(rh.hit.Ng_x, rh.hit.Ng_y, rh.hit.Ng_z);
    const Eigen::Vector3f n = objects[size_t(hit.object)].normal_matrix * ng;
    const float nn = n.norm();
    hit.normal = nn > 0.0f ? Eigen::Vector3f(n / nn) : Eigen::Vector3f(-dir);
    return hit;
  }
};

Picker::Picker() : impl_(std::make_unique<Impl>()) {}
Picker::~Picker() = default;

int Picker::add_mesh(const Mesh& mesh) {
  Impl& im = *impl_;
  Impl::validate(mesh);
  if (im.objects.size() >= size_t(std::numeric_limits<int>::max()))
    throw std::runtime_error("picking: too many objects");
  const int id = int(im.objects.size());
  Object o;
  o.scene = rtcNewScene(im.device);
  o.instance = rtcNewGeometry(im.device, RTC_GEOMETRY_TYPE_INSTANCE);
  if (o.scene == nullptr || o.instance == nullptr) {
    Impl::release(o);
    im.check("creating an object");
    throw std::runtime_error("picking: Embree could not create an object");
  }
  rtcSetGeometryInstancedScene(o.instance, o.scene);
  const Eigen::Matrix4f identity = Eigen::Matrix4f::Identity();
  rtcSetGeometryTransform(o.instance, 0, RTC_FORMAT_FLOAT4X4_COLUMN_MAJOR, identity.data());
  rtcAttachGeometryByID(im.top, o.instance, unsigned(id));
  im.objects.push_back(o);
  try {
    im.check("creating an object");
    im.build_mesh(im.objects.back(), mesh);
  } catch (...) {
    rtcDetachGeometry(im.top, unsigned(id));
    Impl::release(im.objects.back());  // the slot stays, as a removed object
    im.top_dirty = true;
    rtcGetDeviceError(im.device);  // clear
    throw;
  }
  return id;
}

void Picker::update_mesh(int id, const Mesh& mesh) { impl_->build_mesh(impl_->object(id, "update_mesh"), mesh); }

void Picker::remove(int id) {
  Impl& im = *impl_;
  Object& o = im.object(id, "remove");
  rtcDetachGeometry(im.top, unsigned(id));
  Impl::release(o);
  im.top_dirty = true;
  im.check("removing an object");
}

void Picker::set_transform(int id, const Eigen::Matrix4f& T_world_object) {
  Impl& im = *impl_;
  Object& o = im.object(id, "set_transform");
  if (!T_world_object.allFinite())
    throw ArgumentError("picking: set_transform: object " + std::to_string(id) + ": the transform is not finite");
  const Eigen::Matrix3f a = T_world_object.topLeftCorner<3, 3>();
  const float det = a.determinant();
  if (!(std::abs(det) > 1e-12f))
    throw ArgumentError("picking: set_transform: object " + std::to_string(id) + ": the transform is singular");
  // Embree reads the upper 3x4 of a column-major 4x4 and assumes the last row is (0, 0, 0, 1).
  Eigen::Matrix4f t = T_world_object;
  t.row(3) << 0, 0, 0, 1;
  rtcSetGeometryTransform(o.instance, 0, RTC_FORMAT_FLOAT4X4_COLUMN_MAJOR, t.data());
  rtcCommitGeometry(o.instance);
  o.normal_matrix = a.inverse().transpose();
  // A mirroring transform turns counter-clockwise triangles clockwise; the outward side follows
  // the geometry, so the normal keeps pointing out of the mirrored solid.
  im.top_dirty = true;
  im.check("setting an object's transform");
}

void Picker::set_visible(int id, bool visible) {
  Impl& im = *impl_;
  Object& o = im.object(id, "set_visible");
  if (o.visible == visible) return;
  o.visible = visible;
  im.apply_visibility(o);
  im.check("changing an object's visibility");
}

std::optional<PickHit> Picker::pick(const Ray& ray, float max_distance_mm) {
  impl_->commit();
  return impl_->intersect(ray, max_distance_mm);
}

std::vector<std::optional<PickHit>> Picker::pick_many(const std::vector<Ray>& rays, int threads) {
  impl_->commit();
  std::vector<std::optional<PickHit>> out(rays.size());
  const Impl& im = *impl_;
  parallel_for(long(rays.size()), 1024, threads, [&](long b, long e) {
    for (long i = b; i < e; ++i) out[size_t(i)] = im.intersect(rays[size_t(i)], 1e30f);
  });
  return out;
}

}  // namespace og
