#pragma once
// The one writer of every output file a tool writes: the whole file or nothing, and
// durable. The text goes to a new temporary file with a unique name in the target's
// directory (mkstemp, so no user file is ever overwritten or deleted by it), is
// fsync'ed, renamed over the target, and the directory is fsync'ed, so that a power cut
// leaves either the old file or the complete new one, never an empty "complete" file.
#include <string>

namespace pihyst::io {

// Refuses (io::InputError naming `option` and the path) an output path that cannot name
// a file: empty, ending in '/', an existing directory, or in a directory that does not
// exist. Tools call it before any work, so a refused output costs nothing.
void check_output_path(const std::string& path, const std::string& option);

// Throws io::InputError naming the path and the reason; on failure no temporary is left
// and an existing PATH is untouched. The new file gets mode 0666 & ~umask (or the mode
// of the file it replaces).
void write_file_atomically(const std::string& path, const std::string& text);

}  // namespace pihyst::io
