// Scanning DICOM files and grouping their series (dicom_internal.h).
#include "dicom_internal.h"

namespace og::dicom {

/// Scans `files`; a file that looks like DICOM (has the "DICM" magic, or starts like a bare data
/// set) but does not parse is an error naming it (rather than a silently missing slice).
std::unique_ptr<Scan> scan_files(const std::string& path, const std::vector<std::string>& files, bool is_folder) {
  silence_gdcm();
  auto scan = std::make_unique<Scan>();
  for (const gdcm::Tag& t :
       {kCharacterSet, kSopClass, kModality, kSeriesDescription, kPatientName, kPatientId, kSliceThickness, kSpacingBetweenSlices,
        kSeriesUid, kSeriesNumber, kInstanceNumber, kImagePosition, kImageOrientation, kSamplesPerPixel, kPhotometric,
        kNumberOfFrames, kRows, kColumns, kPixelSpacing, kRescaleIntercept, kRescaleSlope})
    scan->scanner.AddTag(t);
  std::vector<std::string> candidates;
  std::vector<bool> part10;
  for (const std::string& f : files) {
    std::string problem;
    const Structure st = check_structure(f, problem);
    if (st == Structure::kTruncated) throw IoError(f, "truncated DICOM file: " + problem);
    if (st == Structure::kCorrupt) throw IoError(f, "corrupt DICOM file: " + problem);
    if (st == Structure::kDirectory) continue;  // DICOMDIR: an index, no images
    if (st == Structure::kNotDicom) {           // not given to GDCM at all
      if (!is_folder) throw IoError(path, "cannot be parsed as DICOM (not a DICOM file, or a truncated or corrupt one)");
      continue;
    }
    candidates.push_back(f);
    part10.push_back(st == Structure::kComplete);
  }
  scan->scanner.Scan(candidates);
  for (size_t n = 0; n < candidates.size(); ++n) {
    const std::string& f = candidates[n];
    if (!scan->scanner.IsKey(f.c_str())) {
      if (!is_folder)
        throw IoError(path, "cannot be parsed as DICOM (not a DICOM file, or a truncated or corrupt one)");
      if (part10[n]) throw IoError(f, "truncated or corrupt DICOM file (GDCM cannot parse it)");
      continue;  // not DICOM: a README, a thumbnail...
    }
    const std::string rows = scan->value(f, kRows), cols = scan->value(f, kColumns);
    if (rows.empty() || cols.empty() || rows == "0" || cols == "0") continue;  // DICOMDIR, reports, ...
    scan->images.push_back(f);
  }
  return scan;
}

std::vector<DicomSeriesInfo> group_series(const Scan& scan, std::map<std::string, std::vector<std::string>>& files_of) {
  std::map<std::string, DicomSeriesInfo> by_uid;
  std::map<std::string, double> number_of;
  for (const std::string& f : scan.images) {
    const std::string uid = scan.value(f, kSeriesUid);
    auto [it, inserted] = by_uid.try_emplace(uid);
    if (inserted) {
      it->second.series_uid = uid;
      it->second.description = scan.text(f, kSeriesDescription);
      it->second.modality = scan.value(f, kModality);
      number_of[uid] = parse_number(scan.value(f, kSeriesNumber)).value_or(std::numeric_limits<double>::max());
    }
    it->second.image_count++;
    files_of[uid].push_back(f);
  }
  std::vector<DicomSeriesInfo> out;
  for (auto& [uid, info] : by_uid) out.push_back(info);
  std::stable_sort(out.begin(), out.end(), [&](const DicomSeriesInfo& a, const DicomSeriesInfo& b) {
    return number_of[a.series_uid] < number_of[b.series_uid];
  });
  return out;
}

std::string describe_series(const std::vector<DicomSeriesInfo>& series) {
  std::string s;
  for (size_t n = 0; n < series.size(); ++n) {
    const DicomSeriesInfo& i = series[n];
    if (n) s += "; ";
    s += (i.series_uid.empty() ? std::string("(no series UID)") : i.series_uid) + " (" +
         std::to_string(i.image_count) + (i.image_count == 1 ? " image" : " images");
    if (!i.modality.empty()) s += ", " + i.modality;
    if (!i.description.empty()) s += ", \"" + i.description + "\"";
    s += ")";
  }
  return s;
}

}  // namespace og::dicom
