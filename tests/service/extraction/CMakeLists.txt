flatsight_add_test(NAME service_extraction_mapping SOURCES mapping_test.cpp
  LIBS flatsight_extraction_shell LABELS service)
flatsight_add_test(NAME service_extraction_roi SOURCES roi_test.cpp
  LIBS flatsight_extraction_shell flatsight::pipeline_sim flatsight::sim flatsight::geometry flatsight::recording LABELS service)
