#pragma once
// Where OrthoGuide finds its data on this machine.
#include <string>

namespace og {

/// OrthoGuide's cache: ${XDG_CACHE_HOME:-$HOME/.cache}/orthoguide (/tmp/orthoguide with neither
/// variable set). Things that can be made again: the sample case, the demo's photograph.
std::string cache_dir();

/// The bundled sample case: $OG_SAMPLE_CASE if set, else
/// ${XDG_CACHE_HOME:-$HOME/.cache}/orthoguide/samples/Cranium.inv3 (put there by
/// tools/fetch-sample.sh). The file may not exist; callers check.
std::string sample_case_path();

/// A volume named on a command line or in a plan script: the word "sample" is the sample case
/// (as in the scripts' `load sample`); any other path is itself.
std::string volume_path_of(const std::string& arg);

}  // namespace og
