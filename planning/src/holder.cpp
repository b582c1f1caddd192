#include "planning/holder.h"

#include <algorithm>
#include <array>
#include <cmath>
#include <cstdio>

#include "engine/error.h"

namespace og::plan {
namespace {

// The bone's parts of at least min_volume_mm3 as labels 1..n of a copy (largest first; smaller
// parts cleared), with their sizes, boxes and whether they reach the scan's edge (fill_values adds
// the values).
struct Parts {
  LabelVolume labels;
  std::vector<BonePart> parts;
};

Parts parts_of(const LabelVolume& bone, const Volume& ct, double min_volume_mm3, int threads) {
  bone.validate();
  ct.validate();
  Parts p;
  p.labels = bone;
  const SplitReport rep = split(p.labels, min_volume_mm3, FragmentPolicy::Drop, 0.0, threads);
  const LabelVolume& lv = p.labels;
  for (const Segment& s : rep.segments) {
    BonePart b;
    b.voxels = s.voxels;
    b.volume_mm3 = s.volume_mm3;
    b.centroid_mm = s.centroid_mm;
    b.largest = s.label == 1;
    p.parts.push_back(b);
  }
  if (p.parts.empty()) return p;
  // The scan's edge: the six faces of the grid.
  const int nx = lv.dims[0], ny = lv.dims[1], nz = lv.dims[2];
  auto touch = [&](int i, int j, int k) {
    if (const uint16_t l = lv.at(i, j, k)) p.parts[l - 1u].at_scan_edge = true;
  };
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j) {
      touch(0, j, k);
      touch(nx - 1, j, k);
    }
  for (int k = 0; k < nz; ++k)
    for (int i = 0; i < nx; ++i) {
      touch(i, 0, k);
      touch(i, ny - 1, k);
    }
  for (int j = 0; j < ny; ++j)
    for (int i = 0; i < nx; ++i) {
      touch(i, j, 0);
      touch(i, j, nz - 1);
    }
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i)
        if (const uint16_t l = lv.at(i, j, k)) p.parts[l - 1u].box_mm.extend(lv.position_mm(i, j, k));
  return p;
}

// The densest-fraction and maximum values of the parts `wants_values` selects, from value
// histograms (1 HU bins over the int16 range).
template <typename WantsValues>
void fill_values(Parts& p, const Volume& ct, double densest_fraction, WantsValues wants_values) {
  const LabelVolume& lv = p.labels;
  const int nx = lv.dims[0], ny = lv.dims[1], nz = lv.dims[2];
  constexpr int kLo = -32768, kBins = 65536;
  std::vector<int> slot(p.parts.size(), -1);
  std::vector<std::vector<uint32_t>> hist;
  for (size_t i = 0; i < p.parts.size(); ++i)
    if (wants_values(p.parts[i])) {
      slot[i] = int(hist.size());
      hist.emplace_back(kBins, 0u);
    }
  for (int k = 0; k < nz; ++k)
    for (int j = 0; j < ny; ++j)
      for (int i = 0; i < nx; ++i) {
        const uint16_t l = lv.at(i, j, k);
        if (l == 0 || slot[l - 1u] < 0) continue;
        const long hu = std::lround(ct_value_at_label_voxel(ct, lv, i, j, k));
        ++hist[size_t(slot[l - 1u])][size_t(std::clamp(hu - kLo, 0L, long(kBins - 1)))];
      }
  for (size_t i = 0; i < p.parts.size(); ++i) {
    if (slot[i] < 0) continue;
    const auto& h = hist[size_t(slot[i])];
    BonePart& b = p.parts[i];
    // From the top: the value below which all but the densest fraction lie, and the maximum.
    const double keep = densest_fraction * double(b.voxels);
    double above = 0;
    bool max_seen = false;
    for (int v = kBins - 1; v >= 0; --v) {
      if (h[size_t(v)] == 0) continue;
      if (!max_seen) {
        b.max_hu = float(v + kLo);
        max_seen = true;
      }
      above += double(h[size_t(v)]);
      if (above > keep) {
        b.dense_hu = float(v + kLo);
        break;
      }
    }
  }
}

void check_rule(const HolderRule& rule) {
  if (!(std::isfinite(rule.min_volume_mm3) && rule.min_volume_mm3 >= 0))
    throw ArgumentError("holder rule: smallest part = " + std::to_string(rule.min_volume_mm3) + " mm3 (must be >= 0)");
  if (!std::isfinite(rule.max_hu)) throw ArgumentError("holder rule: densest value limit is not finite");
  if (!(rule.densest_fraction > 0 && rule.densest_fraction < 1))
    throw ArgumentError("holder rule: densest fraction = " + std::to_string(rule.densest_fraction) + " (must be in (0, 1))");
}

bool candidate(const BonePart& b) { return !b.largest && b.at_scan_edge; }

// Clears in `bone` the voxels of the parts `take` selects; returns them.
template <typename Take>
std::vector<BonePart> clear_parts(LabelVolume& bone, const Parts& p, Take take) {
  std::vector<char> gone(p.parts.size() + 1, 0);
  std::vector<BonePart> out;
  for (size_t i = 0; i < p.parts.size(); ++i)
    if (take(p.parts[i])) {
      gone[i + 1] = 1;
      out.push_back(p.parts[i]);
    }
  for (size_t v = 0; v < bone.labels.size(); ++v)
    if (gone[p.labels.labels[v]]) bone.labels[v] = 0;
  return out;
}

}  // namespace

std::vector<BonePart> find_holder_parts(const LabelVolume& bone, const Volume& ct, const HolderRule& rule, int threads) {
  check_rule(rule);
  Parts p = parts_of(bone, ct, rule.min_volume_mm3, threads);
  fill_values(p, ct, rule.densest_fraction, candidate);
  std::vector<BonePart> out;
  for (const BonePart& b : p.parts)
    if (candidate(b) && b.dense_hu < rule.max_hu) out.push_back(b);
  return out;
}

std::vector<BonePart> remove_holder_parts(LabelVolume& bone, const Volume& ct, const HolderRule& rule, int threads) {
  check_rule(rule);
  Parts p = parts_of(bone, ct, rule.min_volume_mm3, threads);
  fill_values(p, ct, rule.densest_fraction, candidate);
  return clear_parts(bone, p, [&](const BonePart& b) { return candidate(b) && b.dense_hu < rule.max_hu; });
}

BonePart remove_part_at(LabelVolume& bone, const Volume& ct, const Eigen::Vector3d& p_ct_mm, int threads) {
  if (!p_ct_mm.allFinite()) throw ArgumentError("the point on the part to remove is not finite");
  Parts p = parts_of(bone, ct, 0.0, threads);
  const uint16_t l = label_at(p.labels, p_ct_mm);
  char at[96];
  std::snprintf(at, sizeof at, "(%.1f, %.1f, %.1f) mm", p_ct_mm.x(), p_ct_mm.y(), p_ct_mm.z());
  if (l == 0) throw ArgumentError(std::string("no bone within 2 mm of ") + at);
  if (l == 1)
    throw ArgumentError(std::string("the part at ") + at + " is the bone's largest part (the skull); it is not removed");
  const BonePart* chosen = &p.parts[l - 1u];
  fill_values(p, ct, HolderRule{}.densest_fraction, [&](const BonePart& b) { return &b == chosen; });
  return clear_parts(bone, p, [&](const BonePart& b) { return &b == chosen; }).front();
}

std::string describe_value_test(const HolderRule& rule) {
  char s[96];
  std::snprintf(s, sizeof s, "densest %.0f%% under %.0f HU", 100 * rule.densest_fraction, double(rule.max_hu));
  return s;
}

std::string describe(const BonePart& b) {
  char s[200];
  std::snprintf(s, sizeof s, "%.1f cm3 at (%.1f, %.1f, %.1f) mm, densest 1%% %.0f HU%s", b.volume_mm3 / 1000.0,
                b.centroid_mm.x(), b.centroid_mm.y(), b.centroid_mm.z(), double(b.dense_hu),
                b.at_scan_edge ? ", at the scan's edge" : "");
  return s;
}

}  // namespace og::plan
