// Collision of the maxilla against the skull on the sample case at full resolution (the segment
// surfaces of assets/plans/lefort1_sample.ogplan, replayed in-process at start-up), in two poses:
//   pose 0  the maxilla raised 2 mm (+z, superior): T_skull_maxilla = translation(0, 0, 2)
//   pose 1  a 3 deg roll about the CT y axis through the maxilla's centroid, then raised 2 mm
// Every query includes the move: the transform is rebuilt inside the timed loop and nothing else
// (no hierarchy is rebuilt). Entries:
//   BM_CollisionMeshBuild  og::CollisionMesh construction (mesh 0 = skull, 1 = maxilla)
//   BM_Collide             og::collide; mode 0 pairs only (segments off), 1 segments, 2 figures
//                          (penetration, overlap volume); threads 1 or 0 (= all)
//   BM_CgalExact           the exact reference (when CGAL is found): the same rounded coordinates
//                          as og::collide, CGAL::box_intersection_d for candidates and
//                          CGAL::do_intersect with Epick's exact predicates; from scratch per query
//   BM_Fcl                 FCL BVHModel<OBBRSS> (built once, outside the timing), all contacts
//   BM_Vtk                 vtkCollisionDetectionFilter, all contacts, one run (builds its OBB trees)
// At start-up og::collide's pairs are compared with the exact reference in both poses, and every
// BM_Collide run compares its pairs again: any difference prints MISMATCH and the program exits 1.
// The summary at the end gives pairs (missing/extra against the exact set), ms per query and the
// ratios of each reference's time to og::collide's.
//
//   build/bench/og_bench_collision [--benchmark_repetitions=5 --benchmark_enable_random_interleaving=true]
#include <benchmark/benchmark.h>

#include <Eigen/Geometry>
#include <algorithm>
#include <array>
#include <chrono>
#include <cmath>
#include <cstdio>
#include <exception>
#include <filesystem>
#include <iterator>
#include <initializer_list>
#include <map>
#include <memory>
#include <numbers>
#include <optional>
#include <stdexcept>
#include <string>
#include <vector>

#include "bench_main.h"
#include "engine/collision.h"
#include "engine/file_io.h"
#include "engine/mesh.h"
#include "planning/plan_replay.h"
#include "planning/plan_script.h"

#ifdef OG_HAVE_CGAL
#include <CGAL/Exact_predicates_inexact_constructions_kernel.h>
#include <CGAL/box_intersection_d.h>
#include <CGAL/intersections.h>
#endif
#ifdef OG_HAVE_FCL
#include <fcl/fcl.h>
#endif
#ifdef OG_HAVE_VTK
#include "bench_collision_vtk.h"
#endif

namespace {

constexpr double kRaise_mm = 2.0;  ///< both poses raise the maxilla this much along +z (superior)
constexpr double kRoll_deg = 3.0;  ///< pose 1: roll about the CT y axis through the maxilla centroid
constexpr int kPoses = 2;

using Pairs = std::vector<og::TrianglePair>;

double ms_since(std::chrono::steady_clock::time_point t0) {
  return std::chrono::duration<double, std::milli>(std::chrono::steady_clock::now() - t0).count();
}

/// The move of pose `pose` (0 or 1): maps the maxilla's initial CT position into the skull's frame
/// (the CT frame).
Eigen::Isometry3d T_skull_maxilla(int pose, const Eigen::Vector3d& centroid_mm) {
  Eigen::Isometry3d T = Eigen::Isometry3d::Identity();
  if (pose == 1)
    T = Eigen::Translation3d(centroid_mm) * Eigen::AngleAxisd(kRoll_deg * std::numbers::pi / 180.0, Eigen::Vector3d::UnitY()) *
        Eigen::Translation3d(-centroid_mm);
  T.pretranslate(Eigen::Vector3d(0, 0, kRaise_mm));
  return T;
}

/// Pairs of `exact` missing from `found`, and pairs of `found` not in `exact` (both sorted).
struct Difference {
  size_t missing = 0, extra = 0;
  Pairs some_missing, some_extra;  ///< the first few of each, for the report
};
Difference difference(const Pairs& exact, const Pairs& found) {
  Difference out;
  Pairs d;
  std::set_difference(exact.begin(), exact.end(), found.begin(), found.end(), std::back_inserter(d));
  out.missing = d.size();
  out.some_missing.assign(d.begin(), d.begin() + std::ptrdiff_t(std::min<size_t>(d.size(), 5)));
  d.clear();
  std::set_difference(found.begin(), found.end(), exact.begin(), exact.end(), std::back_inserter(d));
  out.extra = d.size();
  out.some_extra.assign(d.begin(), d.begin() + std::ptrdiff_t(std::min<size_t>(d.size(), 5)));
  return out;
}

/// "(a, b) (a, b) ..." for a report line.
std::string pair_list(const Pairs& pairs) {
  std::string s;
  for (const og::TrianglePair& p : pairs)
    s.append(" (").append(std::to_string(p.a)).append(", ").append(std::to_string(p.b)).append(")");
  return s;
}

// ---------------------------------------------------------------------------------------------
// Reference 1: exact, with CGAL.
#ifdef OG_HAVE_CGAL
using K = CGAL::Exact_predicates_inexact_constructions_kernel;

/// A coordinate rounded to the grid og::collide evaluates its predicates on (collision.h).
double round_to_grid(double x_mm) { return std::nearbyint(x_mm / og::kCollisionGrid_mm) * og::kCollisionGrid_mm; }

/// A triangle after rounding: a proper triangle, or (when its corners became collinear) the
/// segment or point it degenerated to, so that CGAL's preconditions hold and the closed set is
/// still tested exactly.
struct ExactPrimitive {
  enum class Kind { Triangle, Segment, Point } kind = Kind::Triangle;
  K::Triangle_3 triangle;
  K::Segment_3 segment;
  K::Point_3 point;
  CGAL::Bbox_3 bbox() const {
    return kind == Kind::Triangle ? triangle.bbox() : kind == Kind::Segment ? segment.bbox() : point.bbox();
  }
};

/// The mesh's triangles as og::collide sees them in A's frame: each vertex float -> double, mapped
/// by T_a_mesh (when given; double precision), then each coordinate rounded to kCollisionGrid_mm.
std::vector<ExactPrimitive> exact_primitives(const og::Mesh& mesh, const Eigen::Isometry3d* T_a_mesh,
                                             size_t& degenerate) {
  std::vector<K::Point_3> v(mesh.vertex_count());
  for (size_t i = 0; i < v.size(); ++i) {
    Eigen::Vector3d p = mesh.positions_mm[i].cast<double>();
    if (T_a_mesh) p = *T_a_mesh * p;
    v[i] = K::Point_3(round_to_grid(p.x()), round_to_grid(p.y()), round_to_grid(p.z()));
  }
  std::vector<ExactPrimitive> out(mesh.triangle_count());
  degenerate = 0;
  for (size_t t = 0; t < out.size(); ++t) {
    const K::Point_3 &p = v[mesh.triangles[t][0]], &q = v[mesh.triangles[t][1]], &r = v[mesh.triangles[t][2]];
    ExactPrimitive& o = out[t];
    if (!CGAL::collinear(p, q, r)) {
      o.triangle = K::Triangle_3(p, q, r);
      continue;
    }
    ++degenerate;
    const K::Point_3 lo = std::min({p, q, r}), hi = std::max({p, q, r});  // the extremes of a collinear set
    if (lo == hi) {
      o.kind = ExactPrimitive::Kind::Point;
      o.point = lo;
    } else {
      o.kind = ExactPrimitive::Kind::Segment;
      o.segment = K::Segment_3(lo, hi);
    }
  }
  return out;
}

/// True when the two closed primitives share a point (CGAL's exact predicates).
bool exact_intersect(const ExactPrimitive& x, const ExactPrimitive& y) {
  using Kind = ExactPrimitive::Kind;
  if (x.kind == Kind::Triangle) {
    if (y.kind == Kind::Triangle) return CGAL::do_intersect(x.triangle, y.triangle);
    if (y.kind == Kind::Segment) return CGAL::do_intersect(x.triangle, y.segment);
    return x.triangle.has_on(y.point);
  }
  if (x.kind == Kind::Segment) {
    if (y.kind == Kind::Triangle) return CGAL::do_intersect(y.triangle, x.segment);
    if (y.kind == Kind::Segment) return CGAL::do_intersect(x.segment, y.segment);
    return x.segment.has_on(y.point);
  }
  if (y.kind == Kind::Triangle) return y.triangle.has_on(x.point);
  if (y.kind == Kind::Segment) return y.segment.has_on(x.point);
  return x.point == y.point;
}

struct ExactResult {
  Pairs pairs;  ///< sorted by (a, b)
  size_t candidates = 0, degenerate_a = 0, degenerate_b = 0;
};

/// Every intersecting (triangle of a, triangle of b) pair, b mapped into a's frame by T_a_b.
ExactResult exact_collide(const og::Mesh& a, const og::Mesh& b, const Eigen::Isometry3d& T_a_b) {
  ExactResult r;
  const std::vector<ExactPrimitive> pa = exact_primitives(a, nullptr, r.degenerate_a);
  const std::vector<ExactPrimitive> pb = exact_primitives(b, &T_a_b, r.degenerate_b);
  using Box = CGAL::Box_intersection_d::Box_with_info_d<double, 3, uint32_t>;
  constexpr uint32_t kFromB = 0x80000000u;  // marks b's boxes, whatever order the callback gets them in
  std::vector<Box> boxes_a, boxes_b;
  boxes_b.reserve(pb.size());
  CGAL::Bbox_3 all_b;
  for (size_t i = 0; i < pb.size(); ++i) {
    boxes_b.emplace_back(pb[i].bbox(), uint32_t(i) | kFromB);
    all_b += pb[i].bbox();
  }
  for (size_t i = 0; i < pa.size(); ++i)  // a's triangles that can meet b at all (closed boxes)
    if (const CGAL::Bbox_3 box = pa[i].bbox(); CGAL::do_overlap(box, all_b)) boxes_a.emplace_back(box, uint32_t(i));
  CGAL::box_intersection_d(boxes_a.begin(), boxes_a.end(), boxes_b.begin(), boxes_b.end(),
                           [&](const Box& x, const Box& y) {
                             uint32_t i = x.info(), j = y.info();
                             if (i & kFromB) std::swap(i, j);
                             j &= ~kFromB;
                             ++r.candidates;
                             if (exact_intersect(pa[i], pb[j])) r.pairs.push_back({i, j});
                           });
  std::sort(r.pairs.begin(), r.pairs.end());
  return r;
}
#endif

// ---------------------------------------------------------------------------------------------
// The pair, og's hierarchies, the exact sets and what was measured.

struct Fixture {
  std::shared_ptr<const og::Mesh> skull, maxilla;
  Eigen::Vector3d maxilla_centroid_mm{0, 0, 0};
  std::optional<og::CollisionMesh> cm_skull, cm_maxilla;
  double replay_ms = 0, og_build_ms = 0;
  bool have_exact = false;
  std::array<Pairs, kPoses> exact;          ///< CGAL's pairs per pose (when have_exact)
  std::array<double, kPoses> exact_ms{};    ///< one run of the reference, at start-up
  std::array<size_t, kPoses> exact_candidates{};
};

/// Findings outside the timings, printed in the summary.
struct Findings {
  bool failed = false;  ///< a mismatch or an error: exit 1
  std::vector<std::string> mismatches;
  std::map<std::string, Difference> vs_exact;  ///< per benchmark name (function/args)
  double fcl_build_ms = 0;
  size_t fcl_bv = 0;
};
Findings& findings() {
  static Findings f;
  return f;
}

/// Checks a result of og::collide against the exact set of its pose; prints MISMATCH loudly (once
/// per run name: Google Benchmark calls each benchmark more than once).
void check_against_exact(const Fixture& fx, int pose, const Pairs& found, const std::string& what) {
  if (!fx.have_exact) return;
  const Difference d = difference(fx.exact[size_t(pose)], found);
  if (d.missing == 0 && d.extra == 0) return;
  findings().failed = true;
  std::string line = std::string("MISMATCH ").append(what).append(" pose ").append(std::to_string(pose));
  line.append(": exact ").append(std::to_string(fx.exact[size_t(pose)].size())).append(" pairs, og::collide ");
  line.append(std::to_string(found.size())).append(", missing ").append(std::to_string(d.missing));
  line.append(", extra ").append(std::to_string(d.extra));
  if (d.missing) line.append("; first missing (skull, maxilla):").append(pair_list(d.some_missing));
  if (d.extra) line.append("; first extra:").append(pair_list(d.some_extra));
  auto& seen = findings().mismatches;
  if (std::find(seen.begin(), seen.end(), line) != seen.end()) return;
  std::fprintf(stderr, "\n*** %s ***\n\n", line.c_str());
  seen.push_back(line);
}

Fixture make_fixture() {
  Fixture fx;
  auto t0 = std::chrono::steady_clock::now();
  const std::filesystem::path plan = OG_COLLISION_PLAN;
  og::plan::ReplayOptions opt;
  opt.base_dir = plan.parent_path().string();
  const og::plan::CaseResult c = og::plan::replay(og::plan::parse_script(og::read_whole_file(plan.string())), opt);
  fx.replay_ms = ms_since(t0);
  const og::plan::CaseSegment* skull = c.find_segment("skull");
  const og::plan::CaseSegment* maxilla = c.find_segment("maxilla");
  if (!skull || !maxilla || !skull->mesh || !maxilla->mesh)
    throw std::runtime_error(plan.string() + ": the replay gave no skull or maxilla surface");
  fx.skull = skull->mesh;
  fx.maxilla = maxilla->mesh;
  fx.maxilla_centroid_mm = maxilla->centroid_mm;
  t0 = std::chrono::steady_clock::now();
  fx.cm_skull.emplace(fx.skull);
  fx.cm_maxilla.emplace(fx.maxilla);
  fx.og_build_ms = ms_since(t0);
  std::printf("bench_collision: %s replayed in %.0f ms: skull %zu triangles, maxilla %zu triangles "
              "(CT frame, mm); og::CollisionMesh build %.0f ms (%zu + %zu nodes)\n",
              plan.filename().c_str(), fx.replay_ms, fx.skull->triangle_count(), fx.maxilla->triangle_count(),
              fx.og_build_ms, fx.cm_skull->node_count(), fx.cm_maxilla->node_count());
  std::printf("  pose 0: maxilla +%.0f mm along z; pose 1: %.0f deg roll about y through the maxilla centroid "
              "(%.1f, %.1f, %.1f) mm, then +%.0f mm along z\n",
              kRaise_mm, kRoll_deg, fx.maxilla_centroid_mm.x(), fx.maxilla_centroid_mm.y(), fx.maxilla_centroid_mm.z(),
              kRaise_mm);
#ifdef OG_HAVE_CGAL
  fx.have_exact = true;
  for (int pose = 0; pose < kPoses; ++pose) {
    t0 = std::chrono::steady_clock::now();
    const ExactResult r = exact_collide(*fx.skull, *fx.maxilla, T_skull_maxilla(pose, fx.maxilla_centroid_mm));
    fx.exact_ms[size_t(pose)] = ms_since(t0);
    fx.exact[size_t(pose)] = r.pairs;
    fx.exact_candidates[size_t(pose)] = r.candidates;
    std::printf("  exact reference (CGAL) pose %d: %zu pairs (%zu box candidates; degenerate after rounding: "
                "%zu skull, %zu maxilla) in %.0f ms\n",
                pose, r.pairs.size(), r.candidates, r.degenerate_a, r.degenerate_b, fx.exact_ms[size_t(pose)]);
  }
  // The gate: og::collide with its default options against the exact set, in both poses.
  for (int pose = 0; pose < kPoses; ++pose) {
    const og::CollisionResult res =
        og::collide(*fx.cm_skull, *fx.cm_maxilla, T_skull_maxilla(pose, fx.maxilla_centroid_mm));
    const Difference d = difference(fx.exact[size_t(pose)], res.pairs);
    std::printf("  check pose %d: exact %zu pairs, og::collide %zu, missing %zu, extra %zu: %s\n", pose,
                fx.exact[size_t(pose)].size(), res.pairs.size(), d.missing, d.extra,
                d.missing || d.extra ? "MISMATCH" : "same pairs");
    check_against_exact(fx, pose, res.pairs, "og::collide (default options, start-up)");
  }
#else
  std::printf("  CGAL not found at configure time: no exact reference, og::collide's pairs are not checked\n");
#endif
  std::fflush(stdout);
  return fx;
}

/// The fixture, made on first use; null (and the run marked failed) when it could not be made.
const Fixture* fixture_or_null() {
  static const std::unique_ptr<const Fixture> fx = []() -> std::unique_ptr<const Fixture> {
    try {
      return std::make_unique<const Fixture>(make_fixture());
    } catch (const std::exception& e) {
      std::fprintf(stderr, "og_bench_collision: %s\n", e.what());
      findings().failed = true;
      return nullptr;
    }
  }();
  return fx.get();
}

/// The run's name as the reporter sees it ("BM_Collide/pose:0/mode:0/threads:1").
std::string run_key(const char* function, std::initializer_list<const char*> arg_names, const benchmark::State& state) {
  std::string key = function;
  int i = 0;
  for (const char* n : arg_names) key.append("/").append(n).append(":").append(std::to_string(state.range(i++)));
  return key;
}

// ---------------------------------------------------------------------------------------------
// og.

void BM_CollisionMeshBuild(benchmark::State& state) {
  const Fixture* fx = fixture_or_null();
  if (!fx) return state.SkipWithError("no fixture (see above)");
  const std::shared_ptr<const og::Mesh>& mesh = state.range(0) == 0 ? fx->skull : fx->maxilla;
  size_t nodes = 0;
  for (auto _ : state) {
    og::CollisionMesh cm(mesh);
    nodes = cm.node_count();
    benchmark::DoNotOptimize(nodes);
  }
  state.counters["triangles"] = double(mesh->triangle_count());
  state.counters["nodes"] = double(nodes);
}
BENCHMARK(BM_CollisionMeshBuild)->ArgName("mesh")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime()
    ->MinTime(1.0);

/// range(0): pose; range(1): 0 pairs only, 1 segments, 2 segments and figures; range(2): threads.
void BM_Collide(benchmark::State& state) {
  const Fixture* fx = fixture_or_null();
  if (!fx) return state.SkipWithError("no fixture (see above)");
  const int pose = int(state.range(0)), mode = int(state.range(1));
  og::CollisionOptions opt;
  opt.segments = mode >= 1;
  opt.figures = mode >= 2;
  opt.threads = int(state.range(2));
  og::CollisionResult res;
  for (auto _ : state) {
    const Eigen::Isometry3d T = T_skull_maxilla(pose, fx->maxilla_centroid_mm);  // the move: a new transform
    res = og::collide(*fx->cm_skull, *fx->cm_maxilla, T, opt);
    benchmark::DoNotOptimize(res.pairs.data());
  }
  const std::string key = run_key("BM_Collide", {"pose", "mode", "threads"}, state);
  check_against_exact(*fx, pose, res.pairs, key);
  if (fx->have_exact) findings().vs_exact[key] = difference(fx->exact[size_t(pose)], res.pairs);
  state.counters["pairs"] = double(res.pairs.size());
  if (opt.segments) {
    state.counters["segments"] = double(res.segments.size());
    state.counters["line_mm"] = res.line_length_mm;
  }
  if (opt.figures) {
    state.counters["penetration_mm"] = res.max_penetration_mm;
    state.counters["overlap_mm3"] = res.overlap_volume_mm3;
  }
}
BENCHMARK(BM_Collide)->ArgNames({"pose", "mode", "threads"})
    ->Args({0, 0, 1})->Args({0, 0, 0})->Args({0, 1, 0})->Args({0, 2, 0})
    ->Args({1, 0, 1})->Args({1, 0, 0})->Args({1, 1, 0})->Args({1, 2, 0})
    ->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(1.0);

// ---------------------------------------------------------------------------------------------
// References.

#ifdef OG_HAVE_CGAL
void BM_CgalExact(benchmark::State& state) {
  const Fixture* fx = fixture_or_null();
  if (!fx) return state.SkipWithError("no fixture (see above)");
  const int pose = int(state.range(0));
  size_t pairs = 0;
  for (auto _ : state) {
    const ExactResult r = exact_collide(*fx->skull, *fx->maxilla, T_skull_maxilla(pose, fx->maxilla_centroid_mm));
    pairs = r.pairs.size();
  }
  state.counters["pairs"] = double(pairs);
  findings().vs_exact[run_key("BM_CgalExact", {"pose"}, state)] = Difference{};
}
BENCHMARK(BM_CgalExact)->ArgName("pose")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(3);
#endif

#ifdef OG_HAVE_FCL
struct FclModels {
  std::shared_ptr<fcl::BVHModel<fcl::OBBRSSd>> skull, maxilla;
};

std::shared_ptr<fcl::BVHModel<fcl::OBBRSSd>> fcl_model(const og::Mesh& m) {
  std::vector<fcl::Vector3d> v;
  std::vector<fcl::Triangle> t;
  v.reserve(m.vertex_count());
  t.reserve(m.triangle_count());
  for (const Eigen::Vector3f& p : m.positions_mm) v.push_back(p.cast<double>());
  for (const auto& tri : m.triangles) t.emplace_back(tri[0], tri[1], tri[2]);
  auto model = std::make_shared<fcl::BVHModel<fcl::OBBRSSd>>();
  model->beginModel(int(t.size()), int(v.size()));
  model->addSubModel(v, t);
  model->endModel();
  return model;
}

/// Both BVHModel<OBBRSS>, built on first use (about 2 s; printed).
const FclModels& fcl_models(const Fixture& fx) {
  static const FclModels models = [&] {
    const auto t0 = std::chrono::steady_clock::now();
    FclModels m{fcl_model(*fx.skull), fcl_model(*fx.maxilla)};
    findings().fcl_build_ms = ms_since(t0);
    findings().fcl_bv = size_t(m.skull->getNumBVs() + m.maxilla->getNumBVs());
    std::printf("FCL BVHModel<OBBRSS> build, skull + maxilla: %.0f ms (%zu bounding volumes)\n",
                findings().fcl_build_ms, findings().fcl_bv);
    std::fflush(stdout);
    return m;
  }();
  return models;
}

void BM_Fcl(benchmark::State& state) {
  const Fixture* fx = fixture_or_null();
  if (!fx) return state.SkipWithError("no fixture (see above)");
  const int pose = int(state.range(0));
  const FclModels& models = fcl_models(*fx);
  fcl::CollisionObjectd skull(models.skull, fcl::Transform3d::Identity());
  fcl::CollisionObjectd maxilla(models.maxilla, fcl::Transform3d::Identity());
  const fcl::CollisionRequestd request(size_t(1) << 30, /*enable_contact=*/false);
  fcl::CollisionResultd result;
  for (auto _ : state) {
    maxilla.setTransform(fcl::Transform3d(T_skull_maxilla(pose, fx->maxilla_centroid_mm).matrix()));  // the move
    result.clear();
    fcl::collide(&skull, &maxilla, request, result);
    benchmark::DoNotOptimize(result.numContacts());
  }
  std::vector<fcl::Contactd> contacts;
  result.getContacts(contacts);
  Pairs pairs;
  for (const fcl::Contactd& c : contacts) pairs.push_back({uint32_t(c.b1), uint32_t(c.b2)});
  std::sort(pairs.begin(), pairs.end());
  pairs.erase(std::unique(pairs.begin(), pairs.end()), pairs.end());
  state.counters["contacts"] = double(contacts.size());
  state.counters["pairs"] = double(pairs.size());
  if (fx->have_exact) findings().vs_exact[run_key("BM_Fcl", {"pose"}, state)] = difference(fx->exact[size_t(pose)], pairs);
}
BENCHMARK(BM_Fcl)->ArgName("pose")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime()->MinTime(1.0);
#endif

#ifdef OG_HAVE_VTK
og::bench::PlainMesh plain(const og::Mesh& m) {
  static_assert(sizeof(Eigen::Vector3f) == 3 * sizeof(float) && sizeof(m.triangles[0]) == 3 * sizeof(uint32_t));
  return {m.positions_mm.front().data(), m.vertex_count(), m.triangles.front().data(), m.triangle_count()};
}

void BM_Vtk(benchmark::State& state) {
  const Fixture* fx = fixture_or_null();
  if (!fx) return state.SkipWithError("no fixture (see above)");
  const int pose = int(state.range(0));
  og::bench::VtkCollision r;
  for (auto _ : state) {
    const Eigen::Matrix<double, 4, 4, Eigen::RowMajor> T = T_skull_maxilla(pose, fx->maxilla_centroid_mm).matrix();
    r = og::bench::vtk_collide(plain(*fx->skull), plain(*fx->maxilla), T.data());
  }
  Pairs pairs;
  for (const auto& [a, b] : r.pairs) pairs.push_back({a, b});
  state.counters["contacts"] = double(r.contacts);
  state.counters["pairs"] = double(pairs.size());
  if (fx->have_exact) findings().vs_exact[run_key("BM_Vtk", {"pose"}, state)] = difference(fx->exact[size_t(pose)], pairs);
}
BENCHMARK(BM_Vtk)->ArgName("pose")->Arg(0)->Arg(1)->Unit(benchmark::kMillisecond)->UseRealTime()->Iterations(1);
#endif

// ---------------------------------------------------------------------------------------------
// The summary.

/// Keeps ms per query and pairs per run (single runs, or the median of repetitions).
class SummaryReporter : public benchmark::ConsoleReporter {
 public:
  void ReportRuns(const std::vector<Run>& runs) override {
    ConsoleReporter::ReportRuns(runs);
    for (const Run& r : runs) {
      const bool aggregate = r.run_type == Run::RT_Aggregate;
      if (aggregate && r.aggregate_name != "median") continue;
      if (r.error_occurred) continue;
      std::string name = r.run_name.function_name;
      if (!r.run_name.args.empty()) name += "/" + r.run_name.args;
      if (!aggregate && median_seen_.count(name)) continue;
      if (aggregate) median_seen_[name] = true;
      ms_[name] = r.GetAdjustedRealTime();  // every entry is in milliseconds
      if (r.counters.count("pairs")) pairs_[name] = double(r.counters.at("pairs"));
    }
  }

  void Summary() const {
    const Fixture* fx = fixture_or_null();
    std::printf("\nsummary: maxilla vs skull on the sample, move included in every query; pairs against the "
                "exact set (CGAL), ms per query (median when repeated)\n");
    if (fx)
      std::printf("  skull %zu triangles, maxilla %zu triangles; og::CollisionMesh build %.0f ms (both, once)",
                  fx->skull->triangle_count(), fx->maxilla->triangle_count(), fx->og_build_ms);
    if (findings().fcl_build_ms > 0) std::printf("; FCL build %.0f ms (both, once)", findings().fcl_build_ms);
    std::printf("\n");
    const double build_skull_ms = get("BM_CollisionMeshBuild/mesh:0"), build_maxilla_ms = get("BM_CollisionMeshBuild/mesh:1");
    if (build_skull_ms > 0 || build_maxilla_ms > 0)
      std::printf("  og::CollisionMesh build (benchmarked): skull %.1f ms, maxilla %.1f ms\n", build_skull_ms, build_maxilla_ms);
    std::printf("  %-36s %4s %7s %7s %6s %10s %12s\n", "method", "pose", "pairs", "missing", "extra", "ms/query",
                "ratio to og");
    for (int pose = 0; pose < kPoses; ++pose) {
      const std::string p = std::to_string(pose);
      const std::string og_ref = "BM_Collide/pose:" + p + "/mode:0/threads:0";
      row("exact reference (CGAL, from scratch)", pose, "BM_CgalExact/pose:" + p, og_ref, fx);
      row("og::collide pairs only, 1 thread", pose, "BM_Collide/pose:" + p + "/mode:0/threads:1", og_ref, fx);
      row("og::collide pairs only, all threads", pose, og_ref, og_ref, fx);
      row("og::collide + segments", pose, "BM_Collide/pose:" + p + "/mode:1/threads:0", og_ref, fx);
      row("og::collide + segments + figures", pose, "BM_Collide/pose:" + p + "/mode:2/threads:0", og_ref, fx);
      row("FCL OBBRSS (built once)", pose, "BM_Fcl/pose:" + p, og_ref, fx);
      row("VTK vtkCollisionDetectionFilter", pose, "BM_Vtk/pose:" + p, og_ref, fx);
    }
    std::printf("  ratio to og = that method's ms / og::collide pairs only, all threads, same pose\n");
#ifndef OG_HAVE_FCL
    std::printf("  FCL not found at configure time (tools/install-deps.sh --bench)\n");
#endif
#ifndef OG_HAVE_VTK
    std::printf("  VTK not found at configure time (tools/install-deps.sh --bench)\n");
#endif
    if (!findings().mismatches.empty()) {
      std::printf("\n*** MISMATCH: og::collide's pairs differ from the exact reference ***\n");
      for (const std::string& m : findings().mismatches) std::printf("  %s\n", m.c_str());
    } else if (fx && fx->have_exact) {
      std::printf("  og::collide found exactly the reference's pairs in every run\n");
    }
    std::fflush(stdout);
  }

 private:
  double get(const std::string& name) const { return ms_.count(name) ? ms_.at(name) : 0.0; }

  void row(const char* what, int pose, const std::string& name, const std::string& og_ref, const Fixture* fx) const {
    if (!ms_.count(name)) return;
    std::printf("  %-36s %4d", what, pose);
    if (pairs_.count(name)) std::printf(" %7.0f", pairs_.at(name)); else std::printf(" %7s", "-");
    if (const auto it = findings().vs_exact.find(name); it != findings().vs_exact.end() && fx && fx->have_exact)
      std::printf(" %7zu %6zu", it->second.missing, it->second.extra);
    else
      std::printf(" %7s %6s", "-", "-");
    std::printf(" %10.2f", get(name));
    if (get(og_ref) > 0 && name != og_ref) std::printf(" %11.2fx", get(name) / get(og_ref));
    std::printf("\n");
  }

  std::map<std::string, double> ms_, pairs_;
  std::map<std::string, bool> median_seen_;
};

}  // namespace

int main(int argc, char** argv) {
  SummaryReporter reporter;
  const int rc = og::bench::run_on_sample("og_bench_collision", argc, argv, reporter);
  if (rc != 0) return rc;
  return findings().failed ? 1 : 0;
}
