flatsight_add_test(NAME unit_pipeline_protocol SOURCES protocol_test.cpp
  LIBS flatsight::pipeline_sim flatsight::common LABELS accuracy TIMEOUT 600)
flatsight_add_test(NAME unit_pipeline_strip_integrator SOURCES strip_integrator_test.cpp
  LIBS flatsight::pipeline flatsight::common)
