// What the running binary was built from, for the files a run writes (summary.json).
#pragma once

#include <string>

namespace mixture {

// `git rev-parse --short HEAD` of the source tree at build time, with "-dirty" when tracked files
// differed from that commit; "unknown" when the tree was not a git checkout.
const char* BuildCommit();

// This process's command line, shell-quoted (set once by main; "" before).
void SetCommandLine(int argc, char** argv);
const std::string& CommandLine();

// The CPU's model name (/proc/cpuinfo's first "model name"), "unknown" where it gives none.
std::string CpuModelName();

}  // namespace mixture
