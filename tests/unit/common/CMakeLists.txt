flatsight_add_test(NAME unit_common_config SOURCES config_test.cpp LIBS flatsight::common)
flatsight_add_test(NAME unit_common_bounded_queue SOURCES bounded_queue_test.cpp LIBS flatsight::common)
flatsight_add_test(NAME unit_common_latency_stats SOURCES latency_stats_test.cpp LIBS flatsight::common)
