#pragma once
// Output files appear whole or not at all: written to PATH.tmp, then renamed.
#include <string>

namespace pihyst::io {

// Throws io::InputError naming the path and the reason; leaves neither PATH.tmp nor a
// partial PATH behind (an existing PATH is untouched on failure).
void write_file_atomically(const std::string& path, const std::string& text);

}  // namespace pihyst::io
