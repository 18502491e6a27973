#pragma once
// The one reader of every input file a tool or ffctl reads (model TOML, ffctl
// configuration, trajectory / input / identification CSV): a regular file of at most
// a documented size, read whole. /dev/zero, a FIFO, a directory or an oversized file is
// refused with io::InputError naming the file, before anything is allocated for it.
#include <cstddef>
#include <string>

#include "pihyst/io/input_error.hpp"

namespace pihyst::io {

struct InputKind {
  const char* name;       // in messages: "model file", "CSV file", ...
  std::size_t max_bytes;  // docs/cli.md "Input files"
};

inline constexpr InputKind model_file_kind{"model file", std::size_t{16} << 20};              // 16 MiB
inline constexpr InputKind config_file_kind{"configuration file", std::size_t{1} << 20};      // 1 MiB
inline constexpr InputKind csv_file_kind{"CSV file", std::size_t{512} << 20};                 // 512 MiB

// The file's bytes. Throws InputError "PATH: ..." when PATH is empty, cannot be opened,
// is a directory ("is a directory, not a <kind>"), is not a regular file, or is larger
// than kind.max_bytes (also when it grows past the limit while being read), or holds
// UTF-16/UTF-32 text (wide_text_encoding).
std::string read_input_file(const std::string& path, const InputKind& kind);

// The name of TEXT's encoding when it is UTF-32 or UTF-16 (by its byte-order mark or, without
// one, by a NUL in every other byte of its first characters), which read_input_file refuses;
// nullptr for anything else.
const char* wide_text_encoding(const std::string& text);

// PATH as messages show it: control bytes escaped, long paths shortened, '' when empty.
std::string path_text(const std::string& path);

}  // namespace pihyst::io
