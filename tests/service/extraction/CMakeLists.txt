flatsight_add_test(NAME service_extraction_mapping SOURCES mapping_test.cpp
  LIBS flatsight_extraction_shell LABELS service)
