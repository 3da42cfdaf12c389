add_library(mixture_common STATIC status.cc logging.cc file_util.cc text_proto.cc json.cc)
mixture_target_defaults(mixture_common)
find_package(ZLIB REQUIRED)  # CRC-32 of demo and weights files
target_link_libraries(mixture_common PUBLIC spdlog::spdlog protobuf::libprotobuf Threads::Threads
                      PRIVATE ZLIB::ZLIB)

# Protobuf messages shared by several roles (config, demonstrations, checkpoint manifests).
protobuf_generate_cpp(MIXTURE_PROTO_SRCS MIXTURE_PROTO_HDRS
  proto/config.proto proto/demo.proto proto/checkpoint.proto proto/study.proto)
add_library(mixture_proto STATIC ${MIXTURE_PROTO_SRCS})
target_include_directories(mixture_proto SYSTEM PUBLIC ${CMAKE_CURRENT_BINARY_DIR})
target_link_libraries(mixture_proto PUBLIC protobuf::libprotobuf)

# The DDS layer: RAII wrapper, message conversion / validation, run plumbing.
add_library(mixture_dds STATIC dds.cc messages.cc runtime.cc)
mixture_target_defaults(mixture_dds)
target_link_libraries(mixture_dds PUBLIC mixture_idl mixture_envs mixture_common)
