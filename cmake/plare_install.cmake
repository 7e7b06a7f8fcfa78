# Install the headers and a relocatable package config with one export set per component, so
# the config can find_dependency() a component's dependencies before reading its targets file.
include(CMakePackageConfigHelpers)
set(PLARE_CMAKE_DIR ${CMAKE_INSTALL_DATADIR}/cmake/plare)

install(DIRECTORY include/plare DESTINATION ${CMAKE_INSTALL_INCLUDEDIR})
foreach(component IN LISTS PLARE_COMPONENTS)
  install(TARGETS plare_${component} EXPORT plare-${component}-targets)
  install(EXPORT plare-${component}-targets NAMESPACE plare::
          DESTINATION ${PLARE_CMAKE_DIR})
endforeach()

configure_package_config_file(cmake/plareConfig.cmake.in
  ${PROJECT_BINARY_DIR}/plareConfig.cmake INSTALL_DESTINATION ${PLARE_CMAKE_DIR})
write_basic_package_version_file(${PROJECT_BINARY_DIR}/plareConfigVersion.cmake
  COMPATIBILITY SameMajorVersion ARCH_INDEPENDENT)
install(FILES ${PROJECT_BINARY_DIR}/plareConfig.cmake ${PROJECT_BINARY_DIR}/plareConfigVersion.cmake
        DESTINATION ${PLARE_CMAKE_DIR})
