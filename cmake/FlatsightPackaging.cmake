# The Debian package: `cpack -G DEB` in the build directory makes flatsight_<version>_<arch>.deb
# with the binaries (/usr/bin), the systemd units (/lib/systemd/system), the default
# configurations (/etc/flatsight, kept as conffiles), the emulator scenarios
# (/usr/share/flatsight/scenarios) and the security script (/usr/share/flatsight/security).
# Its maintainer scripts (deploy/debian/) create the system user `flatsight` and the directories
# the services write to (/var/lib/flatsight/{recordings,strips}, the archive beside them).
# Dependencies are computed from the binaries (dpkg-shlibdeps).

set(flatsight_units
  flatsight-acquisition flatsight-extraction flatsight-integration flatsight-recorder flatsight-hmi-bridge)
foreach(unit ${flatsight_units})
  if(EXISTS ${PROJECT_SOURCE_DIR}/deploy/systemd/${unit}.service)
    install(FILES ${PROJECT_SOURCE_DIR}/deploy/systemd/${unit}.service DESTINATION /lib/systemd/system
            COMPONENT flatsight)
  endif()
endforeach()
file(GLOB flatsight_configs ${PROJECT_SOURCE_DIR}/deploy/config/*.yaml)
install(FILES ${flatsight_configs} ${PROJECT_SOURCE_DIR}/deploy/fastdds/one_host.xml
              ${PROJECT_SOURCE_DIR}/deploy/fastdds/two_hosts.xml ${PROJECT_SOURCE_DIR}/deploy/systemd/flatsight.env
        DESTINATION /etc/flatsight COMPONENT flatsight)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/deploy/scenarios/ DESTINATION share/flatsight/scenarios
        COMPONENT flatsight FILES_MATCHING PATTERN "*.yaml")
install(PROGRAMS ${PROJECT_SOURCE_DIR}/deploy/security/make-site DESTINATION share/flatsight/security
        COMPONENT flatsight)

# The conffiles: every file under /etc the package installs.
set(flatsight_conffiles "")
foreach(f ${flatsight_configs} one_host.xml two_hosts.xml flatsight.env)
  get_filename_component(name ${f} NAME)
  string(APPEND flatsight_conffiles "/etc/flatsight/${name}\n")
endforeach()
file(WRITE ${CMAKE_BINARY_DIR}/debian/conffiles "${flatsight_conffiles}")
configure_file(${PROJECT_SOURCE_DIR}/deploy/debian/postinst ${CMAKE_BINARY_DIR}/debian/postinst COPYONLY)
configure_file(${PROJECT_SOURCE_DIR}/deploy/debian/postrm ${CMAKE_BINARY_DIR}/debian/postrm COPYONLY)

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME flatsight)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_CONTACT "Flatsight <support@flatsight.invalid>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "on-line flatness inspection of rolled products by laser triangulation")
set(CPACK_DEBIAN_PACKAGE_DESCRIPTION
  "Flatsight measures the flatness of steel strip and aluminium foil on the mill: a laser stripe,\n a camera and the strip speed give each longitudinal fibre's length and flatness profiles in\n I-units, published over DDS and to the mill's PLC over Modbus.")
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
set(CPACK_STRIP_FILES ON)
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
set(CPACK_DEBIAN_PACKAGE_DEPENDS "adduser, systemd | systemd-standalone-sysusers")
set(CPACK_DEBIAN_PACKAGE_SECTION science)
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
  ${CMAKE_BINARY_DIR}/debian/conffiles ${CMAKE_BINARY_DIR}/debian/postinst ${CMAKE_BINARY_DIR}/debian/postrm)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
include(CPack)
