// The comparison of a LibTorch archive (a state file of RUN/state/) with the archive this build
// writes for the same file, made on the bytes before LibTorch parses them (state_files.h
// ParseArchive; docs/security.md "Fuzzing"). No LibTorch. Stateless, thread-safe.
#pragma once

#include <string>

#include "common/status.h"

namespace mixture::learner {

// DataLoss unless `bytes` is a zip archive whose
//  * directory is well formed (every offset and size within the file, one disk, the zip64
//    directory end, when present, describing the same directory);
//  * records other than data.pkl and data/<n> are those of `ours` byte for byte, with the same
//    directory records (flags, attributes, extra fields), none missing, added or repeated in
//    another case: the TorchScript source LibTorch compiles on load, its debug pickles and the
//    version records are then this build's own;
//  * data/<n> and data.pkl records are stored uncompressed with ours' directory records (but for
//    sizes and CRC-32), and
//    data.pkl is ours' pickle but for its numbers (the same opcodes, strings, classes and memo
//    reads; memo indices in order; memo stores nobody reads left out of the comparison).
// The messages start "no LibTorch archive of this program: " or "not the archive this program
// writes for this file: "; InternalError when `ours` itself does not pass.
Status CheckArchiveLikeOurs(const std::string& bytes, const std::string& ours);

}  // namespace mixture::learner
