# The recorder's core (services/recorder, no DDS participant): samples are made with the IDL
# type support, as the service's shell makes them.
flatsight_add_test(NAME service_recorder_core SOURCES recorder_test.cpp
  LIBS flatsight::recorder_core flatsight::dds flatsight::recording LABELS service TIMEOUT 120)
