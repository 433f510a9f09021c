// Sensor signal synthesis for evaluation and simulation: ground-truth motion → per-frame site
// readings through the sensor model, with IS-900-like noise, position outliers and dropouts.
// Deterministic for a given seed (own PRNG, independent of the standard library's distributions).
#ifndef POSECAST_CORE_SENSOR_SIGNALS_H_
#define POSECAST_CORE_SENSOR_SIGNALS_H_

#include <cstdint>
#include <vector>

#include "absl/status/statusor.h"
#include "posecast/core/motion.h"
#include "posecast/core/sensor_model.h"

namespace posecast {

struct SignalOptions {
  double position_noise_m = 0.003;     // σ of isotropic Gaussian position noise
  double orientation_noise_deg = 0.5;  // σ of the rotation-vector noise (per axis)
  double outlier_fraction = 0.0;       // fraction of position samples displaced
  double outlier_min_m = 0.20;         // outlier displacement magnitude range (uniform)
  double outlier_max_m = 0.50;
  double dropout_fraction = 0.0;  // fraction of site-samples invalid (position+orientation)
  int dropout_mean_frames = 10;   // dropouts come in bursts of about this many frames
  uint64_t seed = 1;
};

// Readings of a dropout keep their (noisy) values with both validity flags false. Gaussian noise,
// outliers and dropouts draw from separate streams of the seed, so switching one effect on or off
// leaves the others' samples unchanged. time_s = frame / motion.fps.
// Fails when options are out of range (negative σ, fractions outside [0,1], min > max) or the
// layout was made for a skeleton with another DOF count.
absl::StatusOr<std::vector<SensorFrame>> SynthesizeSignals(const Motion& motion,
                                                           const SensorLayout& layout,
                                                           const SignalOptions& options);

}  // namespace posecast

#endif  // POSECAST_CORE_SENSOR_SIGNALS_H_
