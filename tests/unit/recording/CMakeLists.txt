flatsight_add_test(NAME unit_recording_mcap SOURCES mcap_test.cpp LIBS flatsight::recording)
flatsight_add_test(NAME unit_recording_damage SOURCES damage_test.cpp LIBS flatsight::recording
  TIMEOUT 600)
flatsight_add_test(NAME unit_recording_handmade SOURCES handmade_test.cpp
  LIBS flatsight::recording ZLIB::ZLIB)
flatsight_add_test(NAME unit_recording_frame_codec SOURCES frame_codec_test.cpp
  LIBS flatsight::recording ZLIB::ZLIB)
