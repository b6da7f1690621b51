# Read by cpack at package time. A Debian package installs under /usr with its configuration
# in /etc/cablecue; a build configured for another prefix would ship a unit pointing elsewhere.
if(CPACK_GENERATOR STREQUAL "DEB" AND NOT CPACK_CABLECUE_INSTALL_PREFIX STREQUAL "/usr")
  message(FATAL_ERROR "cablecue: the Debian package needs a build configured with "
                      "-DCMAKE_INSTALL_PREFIX=/usr (this one has ${CPACK_CABLECUE_INSTALL_PREFIX})")
endif()
