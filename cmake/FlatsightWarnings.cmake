# flatsight_set_warnings(<target>): the project's warning set, as errors when FLATSIGHT_WERROR is on.
function(flatsight_set_warnings target)
  target_compile_options(${target} PRIVATE -Wall -Wextra -Wpedantic -Wshadow=local -Wnon-virtual-dtor)
  if(FLATSIGHT_WERROR)
    target_compile_options(${target} PRIVATE -Werror)
  endif()
endfunction()
