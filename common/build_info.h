// What the running binary was built from, for the files a run writes (summary.json).
#pragma once

namespace mixture {

// `git rev-parse --short HEAD` of the source tree at build time, with "-dirty" when tracked files
// differed from that commit; "unknown" when the tree was not a git checkout.
const char* BuildCommit();

}  // namespace mixture
