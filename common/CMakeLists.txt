# Below everything: Status, logging, files, config loading, JSON, and the protobuf messages
# (config, demonstrations, checkpoint manifests, study). common/dds is the DDS layer on top.
add_library(mixture_common STATIC status.cc logging.cc file_util.cc text_proto.cc json.cc security.cc
            build_info.cc)
mixture_target_defaults(mixture_common)
# common/git_commit.h: the commit of the tree being built (BuildCommit), checked at every build.
add_custom_target(mixture_git_commit
  COMMAND ${CMAKE_COMMAND} -DSOURCE_DIR=${PROJECT_SOURCE_DIR}
          -DOUTPUT=${CMAKE_CURRENT_BINARY_DIR}/git_commit.h -P ${PROJECT_SOURCE_DIR}/cmake/git_commit.cmake
  BYPRODUCTS ${CMAKE_CURRENT_BINARY_DIR}/git_commit.h VERBATIM)
add_dependencies(mixture_common mixture_git_commit)
find_package(ZLIB REQUIRED)  # CRC-32 of demo and weights files
find_package(nlohmann_json REQUIRED)  # JSON output
target_link_libraries(mixture_common PUBLIC spdlog::spdlog protobuf::libprotobuf Threads::Threads nlohmann_json::nlohmann_json
                      PRIVATE ZLIB::ZLIB)

protobuf_generate_cpp(MIXTURE_PROTO_SRCS MIXTURE_PROTO_HDRS
  proto/config.proto proto/demo.proto proto/checkpoint.proto proto/study.proto)
add_library(mixture_proto STATIC ${MIXTURE_PROTO_SRCS})
target_include_directories(mixture_proto SYSTEM PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(mixture_proto PUBLIC protobuf::libprotobuf)
