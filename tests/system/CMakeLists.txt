add_library(flatsight_test_support STATIC ../support/process.cpp)
target_include_directories(flatsight_test_support PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/../support)
flatsight_set_warnings(flatsight_test_support)

add_executable(dds_peer dds_peer.cpp)
target_link_libraries(dds_peer PRIVATE flatsight::dds)
flatsight_set_warnings(dds_peer)
set_target_properties(dds_peer PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)

flatsight_add_test(NAME system_dds_types SOURCES dds_types_test.cpp
  LIBS flatsight_test_support LABELS system TIMEOUT 600)
target_compile_definitions(system_dds_types PRIVATE DDS_PEER="$<TARGET_FILE:dds_peer>")
add_dependencies(system_dds_types dds_peer flatsight)

flatsight_add_test(NAME system_acquisition SOURCES acquisition_test.cpp
  LIBS flatsight_test_support flatsight::dds LABELS system TIMEOUT 300)
add_dependencies(system_acquisition flatsight-acquisition)
# Its fake GigE Vision cameras and system_faults_sources' use this host's GVCP port (UDP 3956).
set_tests_properties(system_acquisition PROPERTIES RESOURCE_LOCK gige_vision_port)

flatsight_add_test(NAME system_extraction_service SOURCES extraction_service_test.cpp
  LIBS flatsight_test_support flatsight::dds flatsight::sim LABELS system TIMEOUT 600)
add_dependencies(system_extraction_service flatsight flatsight-extraction)

flatsight_add_test(NAME system_chain_services SOURCES chain_services_test.cpp
  LIBS flatsight_test_support flatsight::dds LABELS system TIMEOUT 600)
add_dependencies(system_chain_services flatsight flatsight-acquisition flatsight-extraction flatsight-integration)

flatsight_add_test(NAME system_hmi_bridge SOURCES hmi_bridge_test.cpp
  LIBS flatsight_test_support flatsight::dds LABELS system TIMEOUT 600)
add_dependencies(system_hmi_bridge flatsight-hmi-bridge)

flatsight_add_test(NAME system_recorder SOURCES recorder_test.cpp
  LIBS flatsight_test_support flatsight::dds flatsight::recording LABELS system TIMEOUT 300)
add_dependencies(system_recorder flatsight flatsight-acquisition flatsight-recorder flatsight-hmi-bridge)
# The modes (per-strip, pre-trigger), the PLC's coil (through flatsight-hmi-bridge, written by
# mbpoll), `flatsight record play` and the faults (kill -9, a full disk) as tests of their own, each well under a minute.
foreach(part modes plc play faults)
  add_test(NAME system_recorder_${part} COMMAND system_recorder "[${part}]")
  set_tests_properties(system_recorder_${part} PROPERTIES TIMEOUT 300 LABELS system
    ENVIRONMENT "FLATSIGHT_BIN_DIR=${CMAKE_BINARY_DIR}/bin;FLATSIGHT_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
endforeach()

# Intrinsic calibration on OpenCV's own sample views (Debian opencv-doc, read at test time) and on
# the real chessboard views, against plain OpenCV on the same views.
flatsight_add_test(NAME system_calibrate_opencv_views SOURCES calibrate_opencv_views_test.cpp
  LIBS flatsight_test_support flatsight::geometry opencv_calib3d opencv_imgcodecs opencv_imgproc
       nlohmann_json::nlohmann_json LABELS system TIMEOUT 120)
add_dependencies(system_calibrate_opencv_views flatsight)

# Interoperability with another vendor's DDS: a peer on Eclipse Cyclone DDS's C API, its types
# compiled from the project's IDL by Cyclone's idlc at build time into this build directory.
find_package(CycloneDDS QUIET)
find_program(FLATSIGHT_CYCLONE_IDLC idlc)
if(CycloneDDS_FOUND AND FLATSIGHT_CYCLONE_IDLC)
  enable_language(C)
  idlc_generate(TARGET flatsight_cyclone_idl FILES
    ${PROJECT_SOURCE_DIR}/idl/Frame.idl
    ${PROJECT_SOURCE_DIR}/idl/SpeedSample.idl
    ${PROJECT_SOURCE_DIR}/idl/StripProfile.idl
    ${PROJECT_SOURCE_DIR}/idl/FlatnessProfile.idl
    ${PROJECT_SOURCE_DIR}/idl/StripEvent.idl
    ${PROJECT_SOURCE_DIR}/idl/Recorder.idl
    ${PROJECT_SOURCE_DIR}/idl/StripData.idl
    ${PROJECT_SOURCE_DIR}/idl/Health.idl)
  add_executable(cyclone_peer peers/cyclone_peer.c)
  target_link_libraries(cyclone_peer PRIVATE flatsight_cyclone_idl CycloneDDS::ddsc)
  target_compile_options(cyclone_peer PRIVATE -Wall -Wextra)
  if(FLATSIGHT_WERROR)
    target_compile_options(cyclone_peer PRIVATE -Werror)
  endif()
  set_target_properties(cyclone_peer PROPERTIES C_STANDARD 11 C_STANDARD_REQUIRED ON C_EXTENSIONS OFF
    RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)

  flatsight_add_test(NAME system_cyclone_interop SOURCES cyclone_interop_test.cpp
    LIBS flatsight_test_support flatsight::dds LABELS system TIMEOUT 300)
  target_compile_definitions(system_cyclone_interop PRIVATE
    CYCLONE_PEER="$<TARGET_FILE:cyclone_peer>" DDS_PEER="$<TARGET_FILE:dds_peer>")
  add_dependencies(system_cyclone_interop cyclone_peer dds_peer flatsight
    flatsight-acquisition flatsight-extraction flatsight-integration)
  # Fast DDS's own dynamic type discovery, each in a process where no flatsight type is registered
  # yet (Fast DDS keeps discovered types process-wide): from the TypeObject alone (incomplete for
  # types with an enumeration: expected to fail until Fast DDS fixes it), and through TypeLookup
  # with FLATSIGHT_DDS_TYPE_INFORMATION=1.
  foreach(check type_object type_lookup)
    add_test(NAME system_fastdds_${check} COMMAND system_cyclone_interop "[.${check}]")
    set_tests_properties(system_fastdds_${check} PROPERTIES TIMEOUT 120 LABELS system
      ENVIRONMENT "FLATSIGHT_BIN_DIR=${CMAKE_BINARY_DIR}/bin;FLATSIGHT_SOURCE_DIR=${PROJECT_SOURCE_DIR}")
  endforeach()
else()
  message(STATUS "Cyclone DDS not found (Debian packages cyclonedds-dev and cyclonedds-tools): "
                 "the interoperability test system_cyclone_interop is skipped")
endif()

# MCAP files from libs/recording read by the MCAP TypeScript library (npm @mcap/core, run by
# Debian's node), installed at test time into the build tree; skipped without npm or network.
add_executable(mcap_sample mcap_sample.cpp)
target_link_libraries(mcap_sample PRIVATE flatsight::recording)
flatsight_set_warnings(mcap_sample)
set_target_properties(mcap_sample PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
add_test(NAME system_mcap_npm_check
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/mcap_npm_check.sh $<TARGET_FILE:mcap_sample>
          ${CMAKE_CURRENT_SOURCE_DIR}/mcap_npm_check.mjs ${CMAKE_BINARY_DIR}/tests/mcap_npm
          $<TARGET_FILE:flatsight>)
set_tests_properties(system_mcap_npm_check PROPERTIES TIMEOUT 400 LABELS system SKIP_RETURN_CODE 77)

flatsight_add_test(NAME system_dds_security SOURCES security_test.cpp
  LIBS flatsight_test_support flatsight::dds LABELS system TIMEOUT 600)
target_compile_definitions(system_dds_security PRIVATE DDS_PEER="$<TARGET_FILE:dds_peer>")
add_dependencies(system_dds_security dds_peer flatsight flatsight-acquisition flatsight-extraction
  flatsight-integration flatsight-hmi-bridge)

# The operators' page in Debian's chromium, headless, against a live chain (puppeteer-core from
# npm, installed at test time into the build tree, no browser downloaded); skipped (77) without
# chromium, npm or network.
add_executable(hmi_web_test hmi_web_test.cpp)
target_link_libraries(hmi_web_test PRIVATE flatsight_catch_main flatsight_test_support flatsight::dds)
flatsight_set_warnings(hmi_web_test)
set_target_properties(hmi_web_test PROPERTIES RUNTIME_OUTPUT_DIRECTORY ${CMAKE_BINARY_DIR}/tests)
add_dependencies(hmi_web_test flatsight flatsight-hmi-bridge flatsight-acquisition flatsight-extraction
  flatsight-integration)
add_test(NAME system_hmi_web
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/hmi_web_test.sh $<TARGET_FILE:hmi_web_test>
          ${CMAKE_CURRENT_SOURCE_DIR}/hmi_web_check.mjs ${CMAKE_BINARY_DIR}/tests/hmi_web_npm)
set_tests_properties(system_hmi_web PROPERTIES TIMEOUT 300 LABELS system SKIP_RETURN_CODE 77
  ENVIRONMENT "FLATSIGHT_BIN_DIR=${CMAKE_BINARY_DIR}/bin;FLATSIGHT_SOURCE_DIR=${PROJECT_SOURCE_DIR}")

# Playback of recordings through flatsight-acquisition's recording sources, alone and in front of
# the real extraction and integration.
flatsight_add_test(NAME system_playback SOURCES playback_test.cpp
  LIBS flatsight_test_support flatsight::dds flatsight::recording flatsight::sim LABELS system TIMEOUT 300)
target_include_directories(system_playback PRIVATE ${PROJECT_SOURCE_DIR}/tests/support)
add_dependencies(system_playback flatsight flatsight-acquisition flatsight-extraction flatsight-integration)

flatsight_add_test(NAME system_recording_tools SOURCES recording_tools_test.cpp
  LIBS flatsight_test_support flatsight::recording flatsight::dds LABELS system TIMEOUT 300)
add_dependencies(system_recording_tools flatsight)

# The Debian package made, installed with apt-get, run from its installed paths and purged.
add_test(NAME system_deb_package
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/deb_package_test.sh ${CMAKE_BINARY_DIR} ${PROJECT_SOURCE_DIR})
set_tests_properties(system_deb_package PROPERTIES TIMEOUT 900 LABELS system SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)

flatsight_add_test(NAME system_live_equals_offline SOURCES live_offline_test.cpp
  LIBS flatsight_test_support flatsight::dds LABELS system TIMEOUT 300)
add_dependencies(system_live_equals_offline flatsight flatsight-acquisition flatsight-extraction flatsight-integration)

# The edge box and the control PC as two network namespaces over a 1 Gbit/s veth link (tc tbf):
# compressed frames across, the discovery server with 5 % packet loss, a 5 s cut. Skipped (77)
# where namespaces cannot be made. Serial: it times frames against the link and the CPU.
add_test(NAME system_two_hosts
  COMMAND ${CMAKE_CURRENT_SOURCE_DIR}/two_hosts_test.sh ${CMAKE_BINARY_DIR}/bin ${PROJECT_SOURCE_DIR})
set_tests_properties(system_two_hosts PROPERTIES TIMEOUT 300 LABELS system SKIP_RETURN_CODE 77 RUN_SERIAL TRUE)
