# flatsight_idl_generate(TARGET <name> FILES <idl files...>)
#
# Runs `fastddsgen -typeobject` on each IDL file at build time, into
# ${CMAKE_CURRENT_BINARY_DIR}/generated/<target>, and makes a static library target <name> of the
# generated sources, linked with Fast DDS. Generated code lives only in the build tree.
find_program(FASTDDSGEN_EXECUTABLE fastddsgen REQUIRED)

function(flatsight_idl_generate)
  cmake_parse_arguments(IDL "" "TARGET" "FILES" ${ARGN})
  if(NOT IDL_TARGET OR NOT IDL_FILES)
    message(FATAL_ERROR "flatsight_idl_generate: TARGET and FILES are required")
  endif()
  set(out_dir ${CMAKE_CURRENT_BINARY_DIR}/generated/${IDL_TARGET})
  set(include_dir ${CMAKE_CURRENT_BINARY_DIR}/generated/${IDL_TARGET}/include)
  set(header_dir ${include_dir}/flatsight/idl)
  file(MAKE_DIRECTORY ${header_dir})
  set(sources)
  foreach(idl ${IDL_FILES})
    get_filename_component(idl_abs ${idl} ABSOLUTE)
    get_filename_component(base ${idl} NAME_WE)
    set(outs
      ${header_dir}/${base}.h ${header_dir}/${base}.cxx
      ${header_dir}/${base}PubSubTypes.h ${header_dir}/${base}PubSubTypes.cxx
      ${header_dir}/${base}TypeObject.h ${header_dir}/${base}TypeObject.cxx)
    add_custom_command(
      OUTPUT ${outs}
      COMMAND ${FASTDDSGEN_EXECUTABLE} -typeobject -replace -cs
              -I ${CMAKE_CURRENT_SOURCE_DIR} -d ${header_dir} ${idl_abs}
      DEPENDS ${idl_abs}
      COMMENT "fastddsgen ${base}.idl"
      VERBATIM)
    list(APPEND sources ${header_dir}/${base}.cxx ${header_dir}/${base}PubSubTypes.cxx
                        ${header_dir}/${base}TypeObject.cxx)
  endforeach()
  add_library(${IDL_TARGET} STATIC ${sources})
  # Generated code is not ours to warn about; consumers include it as a system header.
  target_include_directories(${IDL_TARGET} SYSTEM PUBLIC ${include_dir} ${header_dir})
  target_link_libraries(${IDL_TARGET} PUBLIC fastrtps fastcdr)
  set_target_properties(${IDL_TARGET} PROPERTIES POSITION_INDEPENDENT_CODE ON)
endfunction()
