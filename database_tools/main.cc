// posecast-db: builds, inspects, exports and compares motion databases (see docs/posecast-db.md).
#include <iostream>

#include "posecast/dbtools/commands.h"

int main(int argc, char** argv) {
  posecast::dbtools::Args args(argv + 1, argv + argc);
  return posecast::dbtools::RunPosecastDb(args, std::cout, std::cerr);
}
