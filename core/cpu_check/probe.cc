// Configure-time probe (cmake/PosecastCpuLevel.cmake): exits 0 when the build machine's CPU is
// x86-64-v3.
#include "cpu_features.h"

int main() { return PosecastCpuIsX86_64V3() ? 0 : 1; }
