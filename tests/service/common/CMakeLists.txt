flatsight_add_test(NAME service_common_json SOURCES json_test.cpp
  LIBS flatsight::dds LABELS service)
flatsight_add_test(NAME service_common_cdr SOURCES cdr_test.cpp
  LIBS flatsight::dds LABELS service)
# RecordingPlayer (services/common): named with acquisition's recording sources, which play through it.
flatsight_add_test(NAME service_acquisition_recording_player SOURCES recording_player_test.cpp
  LIBS flatsight::dds flatsight::recording LABELS service)
target_include_directories(service_acquisition_recording_player PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
# The topics' QoS (services/common/src/topics.cpp): data sharing for frames only, and what a
# writer of each maps in /dev/shm.
flatsight_add_test(NAME service_common_topics SOURCES topics_test.cpp
  LIBS flatsight::dds flatsight_test_support LABELS service)
# The participant id a new participant takes (services/common/src/participant.cpp).
flatsight_add_test(NAME service_common_participant_id SOURCES participant_id_test.cpp
  LIBS flatsight::dds flatsight_test_support LABELS service)
