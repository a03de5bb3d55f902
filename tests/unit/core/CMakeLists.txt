# Unit tests of the real-time core (rt_planner/core).
stage_add_test(core_spsc_queue_test SOURCES spsc_queue_test.cpp LIBS stage::core LABELS unit)
stage_add_test(core_latest_value_test SOURCES latest_value_test.cpp LIBS stage::core LABELS unit)
stage_add_test(core_pool_test SOURCES pool_test.cpp LIBS stage::core LABELS unit)
stage_add_test(core_latency_histogram_test SOURCES latency_histogram_test.cpp LIBS stage::core LABELS unit)
stage_add_test(core_rt_thread_test SOURCES rt_thread_test.cpp LIBS stage::core LABELS unit)
stage_add_test(core_liveness_test SOURCES liveness_test.cpp LIBS stage::core LABELS unit)
stage_add_test(core_no_alloc_test SOURCES no_alloc_test.cpp LIBS stage::core stage::alloc_guard LABELS unit)
stage_add_test(core_triple_buffer_test SOURCES triple_buffer_test.cpp LIBS stage::core LABELS unit)
