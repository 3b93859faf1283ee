flatsight_add_test(NAME service_acquisition_rate_control SOURCES rate_control_test.cpp
  LIBS flatsight::acquisition LABELS service)
flatsight_add_test(NAME service_acquisition_frame_mapping SOURCES frame_mapping_test.cpp
  LIBS flatsight::acquisition flatsight::recording LABELS service)
flatsight_add_test(NAME service_acquisition_config SOURCES config_test.cpp
  LIBS flatsight::acquisition LABELS service)
flatsight_add_test(NAME service_acquisition_service SOURCES service_test.cpp
  LIBS flatsight::acquisition LABELS service)
flatsight_add_test(NAME service_acquisition_sources SOURCES sources_test.cpp
  LIBS flatsight::acquisition opencv_videoio LABELS service)
flatsight_add_test(NAME service_acquisition_recording_sources SOURCES recording_sources_test.cpp
  LIBS flatsight::acquisition flatsight::recording LABELS service)
target_include_directories(service_acquisition_recording_sources PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
