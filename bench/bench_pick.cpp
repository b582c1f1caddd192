// Ray picking throughput on the sample skull (226 HU, unpadded surface, ~668k triangles):
//   BM_PickerPick      og::Picker::pick, one ray at a time on one core (the instanced scene)
//   BM_EmbreeRaw       rtcIntersect1 on a plain, non-instanced Embree scene of the same mesh
//   BM_PickerPickMany  og::Picker::pick_many on 1 and 2 threads
// All use the same rays: a camera fitted to the skull orbits it (64 views), each view shooting
// through random pixels of a 1024 x 768 viewport, zoomed in so the skull fills it (about 60 % of
// the rays hit bone). Counters: items_per_second = rays/s, and the fraction of rays that hit.
// The single-thread runs are timed in CPU time (robust on a shared machine), pick_many in real
// time. BM_EmbreeRaw/instanced:1 is raw Embree with the Picker's two-level layout, to separate the
// cost of instancing from the wrapper's own. A summary line after the runs gives wrapper / raw
// (medians when repeated).
//
//   build/bench/og_bench_pick [--benchmark_repetitions=5 --benchmark_enable_random_interleaving=true]
#include <benchmark/benchmark.h>
#include <embree3/rtcore.h>

#include <cstdio>
#include <cstring>
#include <filesystem>
#include <limits>
#include <map>
#include <random>
#include <stdexcept>
#include <string>
#include <vector>

#include "bench_main.h"
#include "engine/camera.h"
#include "engine/isosurface.h"
#include "engine/paths.h"
#include "engine/picking.h"
#include "engine/volume_io.h"

namespace {

struct Fixture {
  og::Mesh mesh;
  std::vector<og::Ray> rays;
};

const Fixture& fixture() {
  static const Fixture f = [] {
    Fixture fx;
    og::IsoSurfaceOptions opt;
    opt.iso = og::kIsoBoneHU;
    opt.pad_border = false;
    opt.compute_normals = false;
    fx.mesh = og::extract_isosurface(og::read_inv3(og::sample_case_path()), opt);
    og::Box3 box;
    box.min_mm = Eigen::Vector3f::Constant(std::numeric_limits<float>::max());
    box.max_mm = Eigen::Vector3f::Constant(std::numeric_limits<float>::lowest());
    for (const auto& p : fx.mesh.positions_mm) {
      box.min_mm = box.min_mm.cwiseMin(p);
      box.max_mm = box.max_mm.cwiseMax(p);
    }
    const float w = 1024.0f, h = 768.0f;
    og::Camera cam;
    cam.set_view(og::StandardView::Frontal);
    cam.fit(box, w / h);
    cam.zoom(0.55f);  // a working view: the skull fills the viewport, most rays hit bone
    std::mt19937 rng(2024);
    std::uniform_real_distribution<float> ux(0.0f, w), uy(0.0f, h);
    const int views = 64, per_view = 4096;
    fx.rays.reserve(size_t(views * per_view));
    for (int v = 0; v < views; ++v) {
      cam.orbit(360.0f / float(views) / 0.3f, v % 2 ? 9.0f : -7.0f);  // round the skull, nodding a little
      for (int i = 0; i < per_view; ++i) fx.rays.push_back(cam.screen_ray(ux(rng), uy(rng), w, h));
    }
    const Eigen::Vector3f size = box.max_mm - box.min_mm;
    std::printf("bench_pick: %zu triangles, box %.0f x %.0f x %.0f mm, %zu rays\n", fx.mesh.triangle_count(),
                double(size.x()), double(size.y()), double(size.z()), fx.rays.size());
    return fx;
  }();
  return f;
}

void BM_PickerPick(benchmark::State& state) {
  const Fixture& fx = fixture();
  og::Picker picker;
  picker.add_mesh(fx.mesh);
  picker.pick(fx.rays[0]);  // commit outside the timed loop
  size_t hits = 0, n = 0;
  for (auto _ : state) {
    for (const og::Ray& r : fx.rays) {
      const auto hit = picker.pick(r);
      hits += hit.has_value();
      benchmark::DoNotOptimize(hit);
    }
    n += fx.rays.size();
  }
  state.SetItemsProcessed(int64_t(n));
  state.counters["hit_fraction"] = double(hits) / double(n);
}
BENCHMARK(BM_PickerPick)->Unit(benchmark::kMillisecond)->MinTime(2.0);

/// Raw Embree on the same mesh: range(0) == 0 a plain scene (the mesh in the top-level scene),
/// 1 the mesh in its own scene under one identity instance (what og::Picker builds).
void BM_EmbreeRaw(benchmark::State& state) {
  const Fixture& fx = fixture();
  const bool instanced = state.range(0) != 0;
  RTCDevice device = rtcNewDevice(nullptr);
  RTCScene mesh_scene = rtcNewScene(device);
  RTCGeometry g = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_TRIANGLE);
  const size_t nv = fx.mesh.vertex_count(), nt = fx.mesh.triangle_count();
  auto* v = static_cast<float*>(
      rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_VERTEX, 0, RTC_FORMAT_FLOAT3, 3 * sizeof(float), nv));
  auto* ix = static_cast<uint32_t*>(
      rtcSetNewGeometryBuffer(g, RTC_BUFFER_TYPE_INDEX, 0, RTC_FORMAT_UINT3, 3 * sizeof(uint32_t), nt));
  for (size_t i = 0; i < nv; ++i) std::memcpy(v + 3 * i, fx.mesh.positions_mm[i].data(), 3 * sizeof(float));
  std::memcpy(ix, fx.mesh.triangles.data(), nt * 3 * sizeof(uint32_t));
  rtcCommitGeometry(g);
  rtcAttachGeometry(mesh_scene, g);
  rtcReleaseGeometry(g);
  rtcCommitScene(mesh_scene);
  RTCScene scene = mesh_scene;
  if (instanced) {
    scene = rtcNewScene(device);
    RTCGeometry inst = rtcNewGeometry(device, RTC_GEOMETRY_TYPE_INSTANCE);
    rtcSetGeometryInstancedScene(inst, mesh_scene);
    const Eigen::Matrix4f identity = Eigen::Matrix4f::Identity();
    rtcSetGeometryTransform(inst, 0, RTC_FORMAT_FLOAT4X4_COLUMN_MAJOR, identity.data());
    rtcCommitGeometry(inst);
    rtcAttachGeometry(scene, inst);
    rtcReleaseGeometry(inst);
    rtcCommitScene(scene);
  }
  if (rtcGetDeviceError(device) != RTC_ERROR_NONE) {
    state.SkipWithError("Embree failed to build the scene");
    return;
  }
  size_t hits = 0, n = 0;
  for (auto _ : state) {
    for (const og::Ray& r : fx.rays) {
      RTCIntersectContext ctx;
      rtcInitIntersectContext(&ctx);
      RTCRayHit rh;
      rh.ray.org_x = r.origin_mm.x();
      rh.ray.org_y = r.origin_mm.y();
      rh.ray.org_z = r.origin_mm.z();
      rh.ray.dir_x = r.direction.x();
      rh.ray.dir_y = r.direction.y();
      rh.ray.dir_z = r.direction.z();
      rh.ray.tnear = 0.0f;
      rh.ray.tfar = std::numeric_limits<float>::infinity();
      rh.ray.time = 0.0f;
      rh.ray.mask = std::numeric_limits<unsigned>::max();
      rh.ray.id = 0;
      rh.ray.flags = 0;
      rh.hit.geomID = RTC_INVALID_GEOMETRY_ID;
      rh.hit.instID[0] = RTC_INVALID_GEOMETRY_ID;
      rtcIntersect1(scene, &ctx, &rh);
      hits += rh.hit.geomID != RTC_INVALID_GEOMETRY_ID;
      benchmark::DoNotOptimize(rh);
    }
    n += fx.rays.size();
  }
  state.SetItemsProcessed(int64_t(n));
  state.counters["hit_fraction"] = double(hits) / double(n);
  if (instanced) rtcReleaseScene(scene);
  rtcReleaseScene(mesh_scene);
  rtcReleaseDevice(device);
}
BENCHMARK(BM_EmbreeRaw)->ArgName("instanced")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->MinTime(2.0);

void BM_PickerPickMany(benchmark::State& state) {
  const Fixture& fx = fixture();
  og::Picker picker;
  picker.add_mesh(fx.mesh);
  picker.pick(fx.rays[0]);
  size_t hits = 0, n = 0;
  for (auto _ : state) {
    const auto out = picker.pick_many(fx.rays, int(state.range(0)));
    for (const auto& h : out) hits += h.has_value();
    n += out.size();
  }
  state.SetItemsProcessed(int64_t(n));
  state.counters["hit_fraction"] = double(hits) / double(n);
}
BENCHMARK(BM_PickerPickMany)->ArgName("threads")->Arg(1)->Arg(2)->Unit(benchmark::kMillisecond)->UseRealTime()
    ->MinTime(2.0);

/// Keeps rays/s per benchmark (the mean, when repeated) for the summary.
class SummaryReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const Run& r : runs) {
      // Single runs, or the median of repetitions (robust on a shared machine).
      const bool aggregate = r.run_type == Run::RT_Aggregate;
      if (aggregate && r.aggregate_name != "median") continue;
      std::string name = r.run_name.function_name;
      if (!r.run_name.args.empty()) name += "/" + r.run_name.args;
      if (!r.counters.count("items_per_second")) continue;
      if (!aggregate && median_seen_.count(name)) continue;
      if (aggregate) median_seen_[name] = true;
      rays_per_s_[name] = double(r.counters.at("items_per_second"));
    }
  }
  void Summary() const {
    auto get = [&](const char* n) { return rays_per_s_.count(n) ? rays_per_s_.at(n) : 0.0; };
    const double wrapper = get("BM_PickerPick"), raw = get("BM_EmbreeRaw/instanced:0"),
                 raw_inst = get("BM_EmbreeRaw/instanced:1");
    const double many1 = get("BM_PickerPickMany/threads:1"), many2 = get("BM_PickerPickMany/threads:2");
    std::printf("\nsummary: Picker::pick %.2f M rays/s, raw Embree %.2f M rays/s (instanced %.2f), "
                "wrapper/raw %.3f; pick_many 1 thread %.2f, 2 threads %.2f M rays/s (x%.2f)\n",
                wrapper * 1e-6, raw * 1e-6, raw_inst * 1e-6, raw > 0 ? wrapper / raw : 0.0, many1 * 1e-6,
                many2 * 1e-6, many1 > 0 ? many2 / many1 : 0.0);
  }

 private:
  std::map<std::string, double> rays_per_s_;
  std::map<std::string, bool> median_seen_;
};

}  // namespace

int main(int argc, char** argv) {
  SummaryReporter reporter;
  return og::bench::run_on_sample("og_bench_pick", argc, argv, reporter);
}
