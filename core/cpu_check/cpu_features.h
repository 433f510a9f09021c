// Whether this CPU is x86-64-v3 (AVX2, FMA, BMI2, F16C, …): the level cmake/PosecastCpuLevel.cmake
// compiles posecast for by default. Header-only, so that the configure-time probe and the
// start-up check ask the same question; compile it for baseline x86-64.
#ifndef POSECAST_CORE_CPU_CHECK_CPU_FEATURES_H_
#define POSECAST_CORE_CPU_CHECK_CPU_FEATURES_H_

inline bool PosecastCpuIsX86_64V3() {
  __builtin_cpu_init();
#if defined(__clang__)  // clang 14 knows the features, not the level's name
  return __builtin_cpu_supports("avx2") && __builtin_cpu_supports("fma") &&
         __builtin_cpu_supports("bmi2") && __builtin_cpu_supports("f16c");
#else
  return __builtin_cpu_supports("x86-64-v3");
#endif
}

#endif  // POSECAST_CORE_CPU_CHECK_CPU_FEATURES_H_
