# Writes OUTPUT (a header defining MIXTURE_GIT_COMMIT) with `git rev-parse --short HEAD` of
# SOURCE_DIR, "-dirty" appended when tracked files differ from HEAD, "unknown" without git.
# Run at every build (common/CMakeLists.txt); the header is rewritten only when it changes.
execute_process(COMMAND git -C "${SOURCE_DIR}" rev-parse --short HEAD
                OUTPUT_VARIABLE commit OUTPUT_STRIP_TRAILING_WHITESPACE
                RESULT_VARIABLE rc ERROR_QUIET)
if(NOT rc EQUAL 0 OR commit STREQUAL "")
  set(commit "unknown")
else()
  # --no-optional-locks: never take .git/index.lock (other git commands may be running).
  execute_process(COMMAND git --no-optional-locks -C "${SOURCE_DIR}" diff --quiet HEAD --
                  RESULT_VARIABLE dirty ERROR_QUIET)
  if(NOT dirty EQUAL 0)
    string(APPEND commit "-dirty")
  endif()
endif()
file(WRITE "${OUTPUT}.tmp" "#define MIXTURE_GIT_COMMIT \"${commit}\"\n")
file(COPY_FILE "${OUTPUT}.tmp" "${OUTPUT}" ONLY_IF_DIFFERENT)
file(REMOVE "${OUTPUT}.tmp")
