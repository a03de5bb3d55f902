# Unit tests of rt_planner/app: configuration (with --set overrides, the
# mission section and the rate checks), command line, sd_notify, supervisor state machine,
# shipped configs, the systemd unit, the --stats-out JSON.
stage_add_test(app_config_test SOURCES app_config_test.cpp LIBS stage::app LABELS unit)
stage_add_test(rate_config_test SOURCES rate_config_test.cpp LIBS stage::app LABELS unit)
stage_add_test(shipped_configs_test SOURCES shipped_configs_test.cpp LIBS stage::app LABELS unit)
stage_add_test(command_line_test SOURCES command_line_test.cpp LIBS stage::app LABELS unit)
stage_add_test(sd_notify_test SOURCES sd_notify_test.cpp LIBS stage::app LABELS unit)
stage_add_test(supervisor_test SOURCES supervisor_test.cpp LIBS stage::app LABELS unit)
stage_add_test(cpu_affinity_test SOURCES cpu_affinity_test.cpp LIBS stage::app LABELS unit)
stage_add_test(log_test SOURCES log_test.cpp LIBS stage::app LABELS unit)
stage_add_test(component_test SOURCES component_test.cpp LIBS stage::app LABELS unit)
stage_add_test(app_link_io_test SOURCES link_io_test.cpp LIBS stage::app LABELS unit)
stage_add_test(systemd_unit_test SOURCES systemd_unit_test.cpp LABELS unit)
add_dependencies(systemd_unit_test stage_planner)  # verify needs the ExecStart binary
stage_add_test(mission_config_test SOURCES mission_config_test.cpp LIBS stage::app LABELS unit)
stage_add_test(checkpoint_writer_test SOURCES checkpoint_writer_test.cpp LIBS stage::app LABELS unit)
# The --stats-out JSON is parsed back with nlohmann-json.
find_package(nlohmann_json QUIET)
if(TARGET nlohmann_json::nlohmann_json)
  stage_add_test(run_stats_test SOURCES run_stats_test.cpp
                 LIBS stage::app nlohmann_json::nlohmann_json LABELS unit)
endif()
stage_add_test(sweep_placement_test SOURCES sweep_placement_test.cpp LIBS stage::app LABELS unit)
# The depth thread's processing step (app::TerrainPipeline) on synthetic
# frames from the traversability tests' renderer.
stage_add_test(terrain_pipeline_test SOURCES terrain_pipeline_test.cpp LIBS stage::app LABELS unit)
target_include_directories(terrain_pipeline_test PRIVATE ${CMAKE_SOURCE_DIR}/tests/perf/traversability)
