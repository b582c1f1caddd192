#pragma once
// Anatomical names for the segments a split made, from the landmarks on them: what a surgeon would
// call them, so that a plan made in the window has a `maxilla` for Navigate mode to track without
// a name typed. As `name <segment> at-landmark <landmark>` operations: in the plan, undoable,
// replayed like any other.
#include <vector>

#include "planning/plan_replay.h"
#include "planning/plan_script.h"

namespace og::plan {

/// The names, in this order: skull at N, maxilla at U1, mandible at L1. A name is given only when
///   - its landmark is placed and lies on a segment;
///   - no other of these three landmarks lies on that segment (U1 and N on one piece: the maxilla
///     is not free, and neither name would be true);
///   - that segment still has its default name ("segment-<label>");
///   - no segment has that name already.
std::vector<OpName> anatomical_segment_names(const CaseResult& result);

}  // namespace og::plan
