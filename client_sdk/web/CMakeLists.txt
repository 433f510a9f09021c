# posecast-web (docs/web.md): the gateway library posecast_web (HTTP with Debian's cpp-httplib,
# flags with CLI11) and its pages, compiled in from assets/. Built on the public SDK only.
find_package(CLI11 REQUIRED)
pkg_check_modules(POSECAST_WEB_HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)

# The pages, listed (no GLOB): a new asset is added here.
set(POSECAST_WEB_ASSETS)
foreach(asset calibrate.html index.html login.html style.css viewer.html viewer.js)
  list(APPEND POSECAST_WEB_ASSETS ${CMAKE_CURRENT_SOURCE_DIR}/assets/${asset})
endforeach()
set(POSECAST_WEB_ASSETS_CC ${CMAKE_CURRENT_BINARY_DIR}/assets.cc)
add_custom_command(
  OUTPUT ${POSECAST_WEB_ASSETS_CC}
  COMMAND ${CMAKE_COMMAND} -DOUT=${POSECAST_WEB_ASSETS_CC} "-DFILES=${POSECAST_WEB_ASSETS}"
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake
  DEPENDS ${POSECAST_WEB_ASSETS} ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake
  COMMENT "Embedding the posecast-web pages"
  VERBATIM)

add_library(posecast_web STATIC
    src/access.cc src/feeds.cc src/flags.cc src/gateway.cc src/pose_codec.cc
    ${POSECAST_WEB_ASSETS_CC})
target_include_directories(posecast_web
    PUBLIC ${CMAKE_CURRENT_SOURCE_DIR}/include
    PRIVATE ${CMAKE_CURRENT_SOURCE_DIR}/src)
target_link_libraries(posecast_web
    PUBLIC posecast::client
    PRIVATE PkgConfig::POSECAST_WEB_HTTPLIB CLI11::CLI11 nlohmann_json::nlohmann_json)
posecast_target_defaults(posecast_web)

add_executable(posecast-web ${CMAKE_CURRENT_SOURCE_DIR}/../tools/web_main.cc)
target_link_libraries(posecast-web PRIVATE posecast_web)
posecast_target_defaults(posecast-web)
install(TARGETS posecast-web RUNTIME DESTINATION ${CMAKE_INSTALL_BINDIR})
