flatsight_add_test(NAME service_common_json SOURCES json_test.cpp
  LIBS flatsight::dds LABELS service)
flatsight_add_test(NAME service_common_cdr SOURCES cdr_test.cpp
  LIBS flatsight::dds LABELS service)
