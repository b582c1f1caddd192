#pragma once
// The jobs of OrthoGuide's reader process (engine/isolated.h): what the orthoguide-reader
// executable runs for run_isolated.
//   dicom-list FOLDER            list_dicom_series_in_process, as a ResultWriter listing
//   dicom-read PATH SERIES_UID   read_dicom_in_process, as volume_to_bytes
#include <map>
#include <string>

#include "engine/isolated.h"

namespace og {

std::map<std::string, IsolatedJob> reader_jobs();

}  // namespace og
