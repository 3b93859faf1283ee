# The DDS topic types. Generated at build time by fastddsgen into the build tree (never in git).
flatsight_idl_generate(TARGET flatsight_idl FILES
  Frame.idl
  SpeedSample.idl
  StripProfile.idl
  FlatnessProfile.idl
  StripEvent.idl
  Recorder.idl
  StripData.idl
  Health.idl)
add_library(flatsight::idl ALIAS flatsight_idl)
