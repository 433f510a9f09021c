# VMC tracker input of the agent (posecast/agent/vmc_input.h), in process.
if(TARGET posecast_agent_core)
  posecast_add_test(vmc_input_unit_test
    SOURCES vmc_input_unit_test.cc
    LIBS posecast::agent_core
    LABELS agent)
endif()
