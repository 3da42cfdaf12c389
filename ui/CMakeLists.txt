# The human side: the HTTP server (cpp-httplib) and the sessions behind the pages (record, watch),
# with the page's assets (ui/assets) compiled into the library.
# Debian's cpp-httplib is a compiled library (libcpp-httplib.so) with its header.
find_package(PkgConfig REQUIRED)
pkg_check_modules(HTTPLIB REQUIRED IMPORTED_TARGET cpp-httplib)
find_package(nlohmann_json REQUIRED)

file(GLOB MIXTURE_UI_ASSETS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/assets/*)
set(MIXTURE_UI_ASSETS_CC ${CMAKE_CURRENT_BINARY_DIR}/ui_assets.cc)
add_custom_command(
  OUTPUT ${MIXTURE_UI_ASSETS_CC}
  COMMAND ${CMAKE_COMMAND} -DASSET_DIR=${CMAKE_CURRENT_SOURCE_DIR}/assets -DOUT=${MIXTURE_UI_ASSETS_CC}
          -P ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake
  DEPENDS ${MIXTURE_UI_ASSETS} ${CMAKE_CURRENT_SOURCE_DIR}/embed_assets.cmake
  COMMENT "Embedding the page's assets")

file(GLOB MIXTURE_UI_SRCS CONFIGURE_DEPENDS ${CMAKE_CURRENT_SOURCE_DIR}/*.cc)
add_library(mixture_ui STATIC ${MIXTURE_UI_SRCS} ${MIXTURE_UI_ASSETS_CC})
mixture_target_defaults(mixture_ui)
# The watch session plays policies (actor: the policy probe) and follows runs (DDS).
target_link_libraries(mixture_ui PUBLIC mixture_actor mixture_demos mixture_dds
                      PkgConfig::HTTPLIB nlohmann_json::nlohmann_json Threads::Threads)
