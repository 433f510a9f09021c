// The JSON of one sensor offset in calibration and truth files ("joint", "translation_m",
// "rotation_wxyz", "rotation_deg"), for writers that build such files with nlohmann::json
// (calibration_file.h has the nlohmann-free API).
#ifndef POSECAST_SYNTH_CALIBRATION_FILE_JSON_H_
#define POSECAST_SYNTH_CALIBRATION_FILE_JSON_H_

#include <nlohmann/json.hpp>
#include <string>

#include "posecast/core/sensor_model.h"

namespace posecast::synth {

nlohmann::ordered_json SensorOffsetJson(const std::string& joint, const RigidTransform& offset);

}  // namespace posecast::synth

#endif  // POSECAST_SYNTH_CALIBRATION_FILE_JSON_H_
