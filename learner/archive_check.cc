// Checks of a LibTorch archive's bytes against an archive this build wrote (state_files.cc's
// ParseArchive, before LibTorch parses anything): the zip directory and records, and data.pkl's
// pickle as a stream of opcodes. Reads bytes only; no LibTorch.
#include "learner/archive_check.h"

#include <algorithm>
#include <cctype>
#include <cstdint>
#include <map>
#include <string_view>
#include <vector>

namespace mixture::learner {
namespace {

uint32_t Le(const std::string& b, size_t at, int bytes) {
  uint32_t v = 0;
  for (int i = bytes - 1; i >= 0; --i) v = v << 8 | static_cast<uint8_t>(b[at + i]);
  return v;
}

// One entry of a zip archive's central directory, its data located through its local header.
struct ZipEntry {
  std::string name;
  // The rest of its central directory record (versions, flags, method, time, attributes, extra
  // field, comment; CRC-32, sizes, name length and local header offset zeroed): what else the zip
  // reader goes by (miniz takes an entry with the DOS directory attribute for a directory).
  std::string central;
  uint32_t method = 0;
  size_t compressed = 0, uncompressed = 0;
  size_t data = 0;  // offset of its (compressed) bytes in the archive
};

// The central directory of the zip archive `b`, every offset and size checked against b's size.
StatusOr<std::vector<ZipEntry>> ZipEntries(const std::string& b) {
  const auto bad = [](const std::string& why) {
    return DataLossError("no LibTorch archive of this program: " + why);
  };
  const size_t size = b.size();
  if (size < 22) return bad("too short");
  size_t end = size - 22;
  while (Le(b, end, 4) != 0x06054b50) {
    if (end == 0 || size - end >= 22 + 65535) return bad("no end of central directory");
    --end;
  }
  size_t at = Le(b, end + 16, 4);
  const uint32_t count = Le(b, end + 10, 2);
  if (Le(b, end + 4, 2) != 0 || Le(b, end + 6, 2) != 0 || Le(b, end + 8, 2) != count) return bad("a multi-disk archive");
  // LibTorch writes a zip64 end of central directory too, and miniz goes by it when its locator
  // precedes the end record: it must describe the same directory.
  if (end >= 20 && Le(b, end - 20, 4) == 0x07064b50) {
    const uint64_t z64 = static_cast<uint64_t>(Le(b, end - 20 + 12, 4)) << 32 | Le(b, end - 20 + 8, 4);
    if (z64 > size || size - z64 < 56 || Le(b, z64, 4) != 0x06064b50) return bad("a broken zip64 directory end");
    const auto le64 = [&b](size_t from) { return static_cast<uint64_t>(Le(b, from + 4, 4)) << 32 | Le(b, from, 4); };
    if (le64(z64 + 24) != count || le64(z64 + 32) != count || le64(z64 + 40) != Le(b, end + 12, 4) ||
        le64(z64 + 48) != at || Le(b, z64 + 16, 4) != 0 || Le(b, z64 + 20, 4) != 0) {
      return bad("the zip64 directory end differs from the directory end");
    }
  }
  std::vector<ZipEntry> entries;
  for (uint32_t e = 0; e < count; ++e) {
    if (at > size || size - at < 46 || Le(b, at, 4) != 0x02014b50) return bad("a broken central directory");
    const size_t name_size = Le(b, at + 28, 2);
    if (size - at - 46 < name_size) return bad("a broken central directory");
    ZipEntry z;
    z.name = b.substr(at + 46, name_size);
    const size_t extra_and_comment = Le(b, at + 30, 2) + Le(b, at + 32, 2);
    if (size - at - 46 - name_size < extra_and_comment) return bad("a broken central directory");
    z.central = b.substr(at, 46) + b.substr(at + 46 + name_size, extra_and_comment);
    std::fill_n(z.central.begin() + 16, 12, '\0');  // CRC-32, compressed and uncompressed size
    std::fill_n(z.central.begin() + 28, 2, '\0');   // name length
    std::fill_n(z.central.begin() + 42, 4, '\0');   // local header offset
    z.method = Le(b, at + 10, 2);
    z.compressed = Le(b, at + 20, 4);
    z.uncompressed = Le(b, at + 24, 4);
    const size_t local = Le(b, at + 42, 4);
    if (local > size || size - local < 30 || Le(b, local, 4) != 0x04034b50) {
      return bad("record " + z.name + " has no local header");
    }
    z.data = local + 30 + Le(b, local + 26, 2) + Le(b, local + 28, 2);
    if (z.data > size || size - z.data < z.compressed) return bad("record " + z.name + " reaches past the file");
    entries.push_back(std::move(z));
    at += 46 + name_size + Le(b, at + 30, 2) + Le(b, at + 32, 2);
  }
  return entries;
}

std::string Lower(std::string s) {
  std::transform(s.begin(), s.end(), s.begin(), [](unsigned char c) { return std::tolower(c); });
  return s;
}

// `name` is `prefix`data.pkl (the pickled attributes and tensor headers) or `prefix`data/<digits>
// (a storage's raw bytes): the records whose contents depend on the values written.
bool IsValueRecord(const std::string& name, const std::string& prefix) {
  if (name.compare(0, prefix.size(), prefix) != 0) return false;
  const std::string rest = name.substr(prefix.size());
  if (rest == "data.pkl") return true;
  if (rest.compare(0, 5, "data/") != 0 || rest.size() == 5) return false;
  return std::all_of(rest.begin() + 5, rest.end(), [](unsigned char c) { return std::isdigit(c) != 0; });
}

// One opcode of a pickle with its operand bytes. `number` is 'i' for the integer opcodes
// (BININT1, BININT2, BININT, LONG1) and 'f' for BINFLOAT, whose values a state file may change;
// `memo` 'p' for BINPUT / LONG_BINPUT and 'g' for BINGET / LONG_BINGET, with their index.
struct PickleOp {
  size_t at = 0, size = 0;  // the opcode byte and its operands
  char number = 0;
  char memo = 0;
  uint64_t index = 0;
};

// The operands of pickle opcode `op` other than GLOBAL: fixed bytes, or a length prefix of
// `length_bytes` then that many bytes; marks numbers and memo opcodes in *o. False for an opcode
// outside those LibTorch 1.13's pickler writes (protocol 2).
bool OpShape(uint8_t op, PickleOp* o, uint64_t* operand, int* length_bytes) {
  switch (op) {
    case '(': case '.': case '0': case '1': case '2': case 'N': case 'Q': case 'R': case 'a':
    case 'b': case 'd': case '}': case 'e': case 'l': case ']': case 'o': case 's': case 't':
    case ')': case 'u': case 0x81: case 0x85: case 0x86: case 0x87: case 0x88: case 0x89:
      return true;
    case 'K': *operand = 1; o->number = 'i'; return true;  // BININT1
    case 'M': *operand = 2; o->number = 'i'; return true;  // BININT2
    case 'J': *operand = 4; o->number = 'i'; return true;  // BININT
    case 'G': *operand = 8; o->number = 'f'; return true;  // BINFLOAT
    case 0x8a: *length_bytes = 1; o->number = 'i'; return true;  // LONG1
    case 0x80: *operand = 1; return true;                        // PROTO
    case 'h': case 'q': *operand = 1; o->memo = op == 'q' ? 'p' : 'g'; return true;  // BINGET, BINPUT
    case 'j': case 'r': *operand = 4; o->memo = op == 'r' ? 'p' : 'g'; return true;  // LONG_BINGET, LONG_BINPUT
    case 'X': case 'B': *length_bytes = 4; return true;   // BINUNICODE, BINBYTES
    case 'C': case 0x8c: *length_bytes = 1; return true;  // SHORT_BINBYTES, SHORT_BINUNICODE
    case 0x8d: case 0x8e: *length_bytes = 8; return true; // BINUNICODE8, BINBYTES8
    default: return false;
  }
}

// The opcodes of `p` (a pickle as LibTorch 1.13's pickler writes data.pkl: protocol 2, the
// opcodes its writer uses), each operand's length checked against p's size; DataLoss at an opcode
// outside that set or an operand past the end. Tokenises only: nothing is built.
StatusOr<std::vector<PickleOp>> PickleOps(std::string_view p) {
  std::vector<PickleOp> ops;
  size_t at = 0;
  const auto le = [&p](size_t from, int bytes) {
    uint64_t v = 0;
    for (int i = bytes - 1; i >= 0; --i) v = v << 8 | static_cast<uint8_t>(p[from + i]);
    return v;
  };
  while (at < p.size()) {
    const auto op = static_cast<uint8_t>(p[at]);
    PickleOp o;
    o.at = at;
    uint64_t operand = 0;  // fixed operand bytes
    int length_bytes = 0;  // a length prefix of this many bytes, then that many bytes
    if (op == 'c') {       // GLOBAL: two lines
      size_t end = at + 1;
      for (int line = 0; line < 2; ++line) {
        end = p.find('\n', end);
        if (end == std::string_view::npos) return DataLossError("data.pkl: a GLOBAL past the end");
        ++end;
      }
      operand = end - at - 1;
    } else if (!OpShape(op, &o, &operand, &length_bytes)) {
      return DataLossError("data.pkl: opcode " + std::to_string(op) + " at byte " + std::to_string(at) +
                           " is none LibTorch writes");
    }
    size_t size = 1 + operand;
    if (length_bytes > 0) {
      if (p.size() - at - 1 < static_cast<size_t>(length_bytes)) return DataLossError("data.pkl: a length past the end");
      const uint64_t n = le(at + 1, length_bytes);
      if (n > p.size()) return DataLossError("data.pkl: a length past the end");
      size += length_bytes + n;
    }
    if (p.size() - at < size) return DataLossError("data.pkl: an operand past the end");
    o.size = size;
    if (o.memo != 0) o.index = le(at + 1, static_cast<int>(operand));
    ops.push_back(o);
    at += size;
    if (op == '.') break;  // STOP
  }
  if (ops.empty() || p[ops.back().at] != '.' || at != p.size()) return DataLossError("data.pkl: no STOP at its end");
  return ops;
}

// `ops` of pickle `p` as they can be compared with another pickle's: the memo stores (BINPUT)
// that no later BINGET reads are left out (LibTorch's pickler memoises a tensor that something
// else also holds, so their presence depends on who held the tensors when the file was written),
// the others renumbered in order; each token is the opcode's bytes, or for a number only its kind.
// DataLoss for a memo index out of order (LibTorch's pickler numbers them 0, 1, 2, ...; its
// unpickler grows its memo to the largest index) or a read of an index not stored yet.
StatusOr<std::vector<std::string>> PickleTokens(std::string_view p, const std::vector<PickleOp>& ops) {
  std::vector<bool> read;
  uint64_t puts = 0;
  for (const PickleOp& o : ops) {
    if (o.memo == 'p') {
      if (o.index != puts) return DataLossError("data.pkl: memo index " + std::to_string(o.index) + " out of order");
      ++puts;
      read.push_back(false);
    } else if (o.memo == 'g') {
      if (o.index >= puts) return DataLossError("data.pkl: memo index " + std::to_string(o.index) + " read before it is stored");
      read[o.index] = true;
    }
  }
  std::vector<uint64_t> renumbered(puts, 0);
  uint64_t kept = 0;
  std::vector<std::string> tokens;
  tokens.reserve(ops.size());
  for (const PickleOp& o : ops) {
    if (o.memo == 'p') {
      if (!read[o.index]) continue;
      renumbered[o.index] = kept++;
      tokens.push_back("put " + std::to_string(renumbered[o.index]));
    } else if (o.memo == 'g') {
      tokens.push_back("get " + std::to_string(renumbered[o.index]));
    } else if (o.number != 0) {
      tokens.push_back(std::string("number ") + o.number);
    } else {
      tokens.emplace_back(p.substr(o.at, o.size));
    }
  }
  return tokens;
}

// The pickle `in` is `ours` (data.pkl of the archive this build writes for the file) but for
// its numbers and unread memo stores: the same opcodes with the same operands (strings, classes,
// what each memo read refers to), where an integer or a float may hold another value (a tensor's
// sizes, strides, offset, element count). LibTorch's unpickler then sees no memo index, length
// or class of the file's own (a crafted LONG_BINPUT index made it allocate 32 GB for its memo).
Status CheckPickleLikeOurs(std::string_view in, std::string_view ours) {
  StatusOr<std::vector<PickleOp>> ours_ops = PickleOps(ours);
  if (!ours_ops.ok()) return InternalError("our own " + ours_ops.status().message());
  StatusOr<std::vector<std::string>> ours_tokens = PickleTokens(ours, *ours_ops);
  if (!ours_tokens.ok()) return InternalError("our own " + ours_tokens.status().message());
  ASSIGN_OR_RETURN(const std::vector<PickleOp> in_ops, PickleOps(in));
  ASSIGN_OR_RETURN(const std::vector<std::string> in_tokens, PickleTokens(in, in_ops));
  for (size_t i = 0; i < std::max(in_tokens.size(), ours_tokens->size()); ++i) {
    if (i >= in_tokens.size() || i >= ours_tokens->size() || in_tokens[i] != (*ours_tokens)[i]) {
      return DataLossError("data.pkl differs from ours at its opcode " + std::to_string(i) +
                           " (memo stores nobody reads left out)");
    }
  }
  return Status::Ok();
}

// A directory record with general-purpose flag bit 3 (sizes in a data descriptor) cleared:
// LibTorch's writer sets it on every record but an empty one.
std::string WithoutDescriptorFlag(std::string central) {
  central[8] = static_cast<char>(central[8] & ~0x08);
  return central;
}

// Every record of `b` other than its value records is byte for byte the record of the same name in
// `like` (an archive this build writes for the file), and no record of `like` is missing: the
// TorchScript source LibTorch compiles on load (code/), its debug pickles, constants and version
// records are then ours, whatever the file says, and LibTorch's parsers of them see no outside
// bytes (tests/fuzz/findings-libtorch/: two crashes inside them). Names are compared exactly and,
// as LibTorch looks records up case-insensitively, none may repeat in another case.
Status CheckLikeOurs(const std::string& b, const std::vector<ZipEntry>& entries, const std::string& like,
                     const std::vector<ZipEntry>& like_entries) {
  const auto bad = [](const std::string& why) {
    return DataLossError("not the archive this program writes for this file: " + why);
  };
  if (like_entries.empty()) return bad("(no records to compare with)");
  const std::string& first = like_entries.front().name;
  const std::string prefix = first.substr(0, first.find('/') + 1);
  const std::string pickle = prefix + "data.pkl";
  std::map<std::string, const ZipEntry*> ours;  // every record of `like` but data/<n>
  for (const ZipEntry& z : like_entries) {
    if (z.name == pickle || !IsValueRecord(z.name, prefix)) ours[z.name] = &z;
  }
  if (ours.count(pickle) == 0) return InternalError("our own archive has no " + pickle);
  const std::string their_prefix = entries.empty() ? "" : entries.front().name.substr(0, entries.front().name.find('/') + 1);
  if (their_prefix != prefix) {  // torch::save to a path names the records after the file
    return bad("its records lie under " + their_prefix + ", ours under " + prefix +
               " (state files of builds before 906dfe9, 2026-12-17, which saved them straight to their "
               "paths: resume such a run with the build that wrote it)");
  }
  const ZipEntry& our_pickle = *ours[pickle];
  std::map<std::string, int> seen;  // lower-case names
  for (const ZipEntry& z : entries) {
    if (++seen[Lower(z.name)] > 1) return bad("record " + z.name + " appears twice");
    if (IsValueRecord(z.name, prefix)) {  // stored, with our directory record but for the sizes
      if (z.method != 0 || z.compressed != z.uncompressed) return bad("record " + z.name + " is compressed");
      if (WithoutDescriptorFlag(z.central) != WithoutDescriptorFlag(our_pickle.central)) {
        return bad("the directory entry of " + z.name + " differs from ours (flags, attributes or extra fields)");
      }
      if (z.name != pickle) continue;
      const Status st = CheckPickleLikeOurs(std::string_view(b).substr(z.data, z.compressed),
                                            std::string_view(like).substr(our_pickle.data, our_pickle.compressed));
      if (st.code() == StatusCode::kDataLoss) return bad(st.message());
      RETURN_IF_ERROR(st);
      continue;
    }
    const auto it = ours.find(z.name);
    if (it == ours.end()) return bad("record " + z.name + " is not one of ours");
    const ZipEntry& o = *it->second;
    if (z.central != o.central || z.compressed != o.compressed || z.uncompressed != o.uncompressed ||
        b.compare(z.data, z.compressed, like, o.data, o.compressed) != 0) {
      return bad("record " + z.name + " differs from ours (LibTorch compiles or unpickles it on load)");
    }
  }
  for (const auto& [name, entry] : ours) {  // every other name was refused above
    if (seen.count(Lower(name)) == 0) return bad("record " + name + " is missing");
  }
  return Status::Ok();
}

}  // namespace

Status CheckArchiveLikeOurs(const std::string& bytes, const std::string& ours) {
  ASSIGN_OR_RETURN(const std::vector<ZipEntry> entries, ZipEntries(bytes));
  StatusOr<std::vector<ZipEntry>> our_entries = ZipEntries(ours);
  if (!our_entries.ok()) return InternalError("our own archive: " + our_entries.status().message());
  return CheckLikeOurs(bytes, entries, ours, *our_entries);
}

}  // namespace mixture::learner
