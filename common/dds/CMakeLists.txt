# The DDS layer: RAII wrapper, message conversion / validation, run plumbing.
# The shipped loopback profile (deploy/cyclonedds.xml) compiled in: the profile a process uses
# when CYCLONEDDS_URI is unset (common/dds/profile.h).
file(READ ${PROJECT_SOURCE_DIR}/deploy/cyclonedds.xml MIXTURE_LOOPBACK_XML)
string(REGEX REPLACE "<\\?xml[^>]*>" "" MIXTURE_LOOPBACK_XML "${MIXTURE_LOOPBACK_XML}")
string(REGEX REPLACE "<!--[^>]*-->" "" MIXTURE_LOOPBACK_XML "${MIXTURE_LOOPBACK_XML}")
string(REGEX REPLACE "[\r\n]+ *" "" MIXTURE_LOOPBACK_XML "${MIXTURE_LOOPBACK_XML}")
configure_file(loopback_profile.cc.in ${CMAKE_CURRENT_BINARY_DIR}/loopback_profile.cc @ONLY)
set_property(DIRECTORY APPEND PROPERTY CMAKE_CONFIGURE_DEPENDS ${PROJECT_SOURCE_DIR}/deploy/cyclonedds.xml)
add_library(mixture_dds STATIC dds.cc messages.cc profile.cc runtime.cc
            ${CMAKE_CURRENT_BINARY_DIR}/loopback_profile.cc)
mixture_target_defaults(mixture_dds)
target_link_libraries(mixture_dds PUBLIC mixture_idl mixture_core mixture_demos mixture_common)
