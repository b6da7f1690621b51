# What `cmake --install` puts where, and the Debian package CPack makes of it
# (`cmake --build build --target package` or `cpack -G DEB` in the build directory;
# docs/packaging.md). The package always installs under /usr, whatever CMAKE_INSTALL_PREFIX.
include(GNUInstallDirs)

set(cablecue_config_files
    cablecue.yaml machine.yaml controller.yaml plant.yaml estimator.yaml can.yaml daemon.yaml)

install(TARGETS cablecued cablecuectl cablecue-send cablecue-sim cablecue-replay cablecue-qpbench
                cablecue-maneuver
        RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
# The unit and the configuration: their places depend on the prefix, which is known only at
# install time (--prefix, or /usr when cpack installs): packaging/install-generated.cmake.in.
list(TRANSFORM cablecue_config_files PREPEND "\"${PROJECT_SOURCE_DIR}/config/"
     OUTPUT_VARIABLE cablecue_config_sources_quoted)
list(TRANSFORM cablecue_config_sources_quoted APPEND "\"")
list(JOIN cablecue_config_sources_quoted " " cablecue_config_sources_quoted)
configure_file(${PROJECT_SOURCE_DIR}/packaging/install-generated.cmake.in
               ${PROJECT_BINARY_DIR}/packaging/install-generated.cmake @ONLY)
install(SCRIPT ${PROJECT_BINARY_DIR}/packaging/install-generated.cmake)
install(FILES ${PROJECT_SOURCE_DIR}/systemd/cablecue.sysusers
        DESTINATION lib/sysusers.d RENAME cablecue.conf)
install(FILES ${PROJECT_SOURCE_DIR}/systemd/cablecue.tmpfiles
        DESTINATION lib/tmpfiles.d RENAME cablecue.conf)
install(FILES ${PROJECT_SOURCE_DIR}/packaging/80-can0.network
        DESTINATION ${CMAKE_INSTALL_DATADIR}/cablecue/examples)
install(FILES ${PROJECT_SOURCE_DIR}/packaging/completion/cablecuectl.bash
        DESTINATION ${CMAKE_INSTALL_DATADIR}/bash-completion/completions RENAME cablecuectl)

install(PROGRAMS ${PROJECT_SOURCE_DIR}/tools/plot_telemetry.py
                 ${PROJECT_SOURCE_DIR}/tools/plot_replay.py
        DESTINATION ${CMAKE_INSTALL_DATADIR}/cablecue/tools)
install(DIRECTORY ${PROJECT_SOURCE_DIR}/data/maneuvers DESTINATION ${CMAKE_INSTALL_DATADIR}/cablecue)

# Every document: the pages link to each other.
file(GLOB cablecue_docs ${PROJECT_SOURCE_DIR}/docs/*.md)
install(FILES ${PROJECT_SOURCE_DIR}/README.md ${cablecue_docs}
              ${PROJECT_SOURCE_DIR}/packaging/copyright
        DESTINATION ${CMAKE_INSTALL_DOCDIR})

# The changelog Debian wants (a native package: changelog.gz), compressed like the man pages.
configure_file(${PROJECT_SOURCE_DIR}/packaging/changelog.in ${PROJECT_BINARY_DIR}/packaging/changelog
               @ONLY)
add_custom_command(
  OUTPUT ${PROJECT_BINARY_DIR}/packaging/changelog.gz
  COMMAND gzip -9n -c ${PROJECT_BINARY_DIR}/packaging/changelog > ${PROJECT_BINARY_DIR}/packaging/changelog.gz
  DEPENDS ${PROJECT_BINARY_DIR}/packaging/changelog)
add_custom_target(cablecue_changelog ALL DEPENDS ${PROJECT_BINARY_DIR}/packaging/changelog.gz)
install(FILES ${PROJECT_BINARY_DIR}/packaging/changelog.gz DESTINATION ${CMAKE_INSTALL_DOCDIR})

# Man pages, compressed as Debian wants them (gzip -n: reproducible).
set(cablecue_man_pages cablecued.8 cablecuectl.1)
set(cablecue_man_outputs)
foreach(page IN LISTS cablecue_man_pages)
  set(out ${PROJECT_BINARY_DIR}/packaging/man/${page}.gz)
  add_custom_command(
    OUTPUT ${out}
    COMMAND ${CMAKE_COMMAND} -E make_directory ${PROJECT_BINARY_DIR}/packaging/man
    COMMAND gzip -9n -c ${PROJECT_SOURCE_DIR}/packaging/man/${page} > ${out}
    DEPENDS ${PROJECT_SOURCE_DIR}/packaging/man/${page}
    COMMENT "Compressing man page ${page}")
  list(APPEND cablecue_man_outputs ${out})
  string(REGEX REPLACE ".*\\.([0-9])$" "\\1" section ${page})
  install(FILES ${out} DESTINATION ${CMAKE_INSTALL_MANDIR}/man${section})
endforeach()
add_custom_target(cablecue_man_pages ALL DEPENDS ${cablecue_man_outputs})

# ---- Debian package ----
# The package installs under /usr, its configuration in /etc/cablecue.
set(CPACK_PACKAGING_INSTALL_PREFIX /usr)
# conffiles: dpkg keeps an edited /etc/cablecue/*.yaml on upgrade (and asks).
set(cablecue_conffiles "")
foreach(f IN LISTS cablecue_config_files)
  string(APPEND cablecue_conffiles "/etc/cablecue/${f}\n")
endforeach()
file(WRITE ${PROJECT_BINARY_DIR}/packaging/deb/conffiles "${cablecue_conffiles}")
foreach(script postinst postrm)
  configure_file(${PROJECT_SOURCE_DIR}/packaging/deb/${script}
                 ${PROJECT_BINARY_DIR}/packaging/deb/${script} @ONLY)
endforeach()

set(CPACK_GENERATOR DEB)
set(CPACK_PACKAGE_NAME cablecue)
set(CPACK_PACKAGE_VERSION ${PROJECT_VERSION})
set(CPACK_PACKAGE_CONTACT "cablecue maintainers <maintainers@users.noreply.cablecue.example>")
set(CPACK_PACKAGE_DESCRIPTION_SUMMARY "real-time NMPC motion cueing for cable-robot simulators")
# Long description: lines of at most 80 characters (lintian), joined with newlines.
string(CONCAT CPACK_PACKAGE_DESCRIPTION
    "cablecued drives the eight CiA 402 winch drives of a cable-robot motion\n"
    "simulator over SocketCAN and moves the platform so that the rider feels the\n"
    "specific force and angular velocity a vehicle simulation asks for.\n"
    "cablecuectl operates it, cablecue-sim emulates the drives and cablecue-replay\n"
    "runs the controller offline.")
set(CPACK_DEBIAN_FILE_NAME DEB-DEFAULT)            # cablecue_<version>_<arch>.deb
set(CPACK_DEBIAN_PACKAGE_RELEASE "")
set(CPACK_DEBIAN_PACKAGE_SECTION misc)
set(CPACK_DEBIAN_PACKAGE_PRIORITY optional)
set(CPACK_DEBIAN_PACKAGE_HOMEPAGE "https://cablecue.invalid/")
set(CPACK_DEBIAN_PACKAGE_SHLIBDEPS ON)
# systemd-sysusers and systemd-tmpfiles run from postinst.
set(CPACK_DEBIAN_PACKAGE_DEPENDS "systemd")
# The plotting scripts in /usr/share/cablecue/tools need python3 with matplotlib and numpy.
set(CPACK_DEBIAN_PACKAGE_SUGGESTS "can-utils, python3, python3-matplotlib, python3-numpy")
set(CPACK_DEBIAN_PACKAGE_CONTROL_EXTRA
    ${PROJECT_BINARY_DIR}/packaging/deb/conffiles ${PROJECT_BINARY_DIR}/packaging/deb/postinst
    ${PROJECT_BINARY_DIR}/packaging/deb/postrm)
set(CPACK_DEBIAN_PACKAGE_CONTROL_STRICT_PERMISSION ON)
set(CPACK_STRIP_FILES ON)
include(CPack)
