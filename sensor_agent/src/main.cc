// posecast-agent: see posecast/agent/cli.h.
#include "posecast/agent/cli.h"

int main(int argc, char** argv) { return posecast::agent::AgentMain(argc, argv); }
