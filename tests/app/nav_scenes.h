#pragma once
// Navigate-mode states the golden snapshots stage with injected samples and a fixed clock: no
// tracker; the registration loaded (its residuals shown); 0.3 s into the registration pose's hold;
// tracking with the maxilla at its plan; tracking 2.5 mm off (CT +x: beyond the default 2 mm red
// line, not on it); the maxilla marker missing; the samples 250 ms old; collecting fiducials with
// the probe.
#include <functional>

namespace og::app {
class Session;
}

namespace og::test {

enum class NavScene { Disconnected, Registration, Capturing, WithinTolerance, OutOfTolerance, ToolMissing, Stale, Collecting };

/// Stages Navigate mode in `scene` on the session's current plan (a segment "maxilla"): fixed
/// tracker poses (tools "head", "maxilla", "probe" at 60 Hz), a registration T_ct_tracker, the
/// two captures (each held still for the default 0.5 s), then the live samples; the clock is
/// fixed. Throws when the plan has no maxilla.
void stage_nav_scene(og::app::Session& session, NavScene scene);

/// The snapshot hook (SnapshotOptions::stage) for `scene`, with the panel scrolled as its golden shows it.
std::function<void(og::app::Session&)> nav_scene(NavScene scene);

}  // namespace og::test
