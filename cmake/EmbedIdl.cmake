# Writes OUT: a C++ fragment `kIdlTexts`, an array of {file name, text} pairs, one per IDL file in
# IDL_DIR. Run at build time (cmake -P) so that an edited IDL file is embedded again.
file(GLOB idl_files RELATIVE ${IDL_DIR} ${IDL_DIR}/*.idl)
list(SORT idl_files)
set(body "// Generated from idl/*.idl by cmake/EmbedIdl.cmake. Do not edit.\n")
string(APPEND body "#include <string_view>\n#include <utility>\n")
string(APPEND body "inline constexpr std::pair<std::string_view, std::string_view> kIdlTexts[] = {\n")
foreach(f ${idl_files})
  file(READ ${IDL_DIR}/${f} text)
  string(APPEND body "  {\"${f}\", R\"flatsight_idl(${text})flatsight_idl\"},\n")
endforeach()
string(APPEND body "};\n")
file(WRITE ${OUT} "${body}")
