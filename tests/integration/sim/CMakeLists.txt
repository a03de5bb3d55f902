# Simulator integration tests: the base firmware simulator against the
# planner side (fw::PlannerTx, FwRx, BaseLink) over the UDP CAN tunnel on
# loopback, on free ports (no fixed port, no resource lock).
if(NOT TARGET stage::sim)
  return()
endif()
if(TARGET stage::alloc_guard)
  stage_add_test(sim_base_firmware_link_test SOURCES base_firmware_sim_link_test.cpp
                 LIBS stage::sim stage::fw stage::alloc_guard LABELS integration)
  target_compile_definitions(sim_base_firmware_link_test PRIVATE STAGE_SIM_HAVE_ALLOC_GUARD=1)
else()
  stage_add_test(sim_base_firmware_link_test SOURCES base_firmware_sim_link_test.cpp
                 LIBS stage::sim stage::fw LABELS integration)
endif()
