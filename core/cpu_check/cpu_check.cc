// Part of core when posecast is compiled for x86-64-v3 (cmake/PosecastCpuLevel.cmake), linked
// into every program, and compiled itself for baseline x86-64: before any other initialiser can
// execute an AVX2 instruction, it checks the CPU and, on an older one, exits with a message that
// names the fix rather than dying of an illegal instruction.
#include <unistd.h>

#include "cpu_features.h"

// Requested by every program's link (posecast_cpu_check), so that the linker takes this object
// out of the static library although nothing calls into it.
extern "C" const char posecast_cpu_check_anchor = 0;

namespace {

// Priority 101: before the C++ static initialisers of every other object (default priority).
__attribute__((constructor(101))) void RequireX86_64V3() {
  if (PosecastCpuIsX86_64V3()) return;
  static constexpr char kMessage[] =
      "posecast: this program was compiled for x86-64-v3 CPUs (AVX2, FMA, BMI2: Intel Haswell, "
      "AMD Excavator or newer) and this CPU is older; rebuild with "
      "cmake -DPOSECAST_CPU=baseline (docs/performance.md, \"CPU level\")\n";
  const ssize_t ignored = ::write(2, kMessage, sizeof(kMessage) - 1);
  (void)ignored;
  ::_exit(1);
}

}  // namespace
