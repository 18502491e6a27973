// The folders mirror the libraries (docs/library.md, "The libraries and their folders"):
// every row of that table names a target whose headers sit in include/pihyst/<name>/ and
// sources in src/<name>/, all in namespace pihyst::<name>; every folder of include/pihyst/
// and src/ is a row; and each library's CMakeLists.txt defines the target it is named for.
#include <gtest/gtest.h>

#include <filesystem>
#include <fstream>
#include <map>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

namespace {

namespace fs = std::filesystem;
const fs::path kSource = PIHYST_SOURCE_DIR;

std::string read_text(const fs::path& p) {
  std::ifstream in(p, std::ios::binary);
  std::ostringstream ss;
  ss << in.rdbuf();
  return ss.str();
}

struct Row {
  std::string target;     // "io"
  bool compiled = false;  // a sources column other than "—"
};

// The table's rows, by target name (pihyst::<name>).
std::map<std::string, Row> documented_libraries() {
  const std::string doc = read_text(kSource / "docs/library.md");
  const auto start = doc.find("## The libraries and their folders");
  EXPECT_NE(start, std::string::npos) << "docs/library.md has no section 'The libraries and their folders'";
  std::map<std::string, Row> rows;
  if (start == std::string::npos) return rows;
  std::istringstream in(doc.substr(start));
  std::string line;
  const std::regex row(R"(^\| `pihyst::(\w+)` \| [^|]+\| [^|]+\| [^|]+\| ([^|]+)\|)");
  while (std::getline(in, line)) {
    if (line.rfind("## ", 0) == 0 && !rows.empty()) break;
    std::smatch m;
    if (std::regex_search(line, m, row)) rows[m[1]] = Row{m[1], m[2].str().find("src/") != std::string::npos};
  }
  return rows;
}

// The namespaces a file opens at its top level (skips detail and anonymous ones).
std::set<std::string> namespaces_of(const fs::path& p) {
  const std::string text = read_text(p);
  std::set<std::string> out;
  const std::regex ns(R"(^namespace (pihyst(?:::\w+)*) \{)", std::regex::multiline);
  for (auto it = std::sregex_iterator(text.begin(), text.end(), ns); it != std::sregex_iterator(); ++it)
    out.insert((*it)[1]);
  return out;
}

std::set<std::string> subfolders(const fs::path& dir) {
  std::set<std::string> out;
  for (const auto& e : fs::directory_iterator(dir))
    if (e.is_directory()) out.insert(e.path().filename().string());
  return out;
}

TEST(Layering, IncludeFoldersMirrorTheLibraries) {
  const auto rows = documented_libraries();
  ASSERT_GE(rows.size(), 10u);
  // core's own folders: the root headers and control/ (pihyst::control).
  const std::set<std::string> core_folders = {"control"};

  for (const auto& folder : subfolders(kSource / "include/pihyst")) {
    if (core_folders.count(folder)) continue;
    EXPECT_TRUE(rows.count(folder)) << "include/pihyst/" << folder << "/ is no library of docs/library.md's table";
  }
  for (const auto& folder : subfolders(kSource / "src")) {
    auto it = rows.find(folder);
    EXPECT_TRUE(it != rows.end() && it->second.compiled)
        << "src/" << folder << "/ is no compiled library of docs/library.md's table";
  }

  for (const auto& [name, row] : rows) {
    if (name == "core") continue;
    const fs::path inc = kSource / "include/pihyst" / name;
    ASSERT_TRUE(fs::is_directory(inc)) << "pihyst::" << name << " has no folder include/pihyst/" << name;
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(inc)) files.push_back(e.path());
    const fs::path src = kSource / "src" / name;
    EXPECT_EQ(fs::is_directory(src), row.compiled) << "src/" << name << " against the table's sources column";
    if (fs::is_directory(src)) {
      for (const auto& e : fs::directory_iterator(src))
        if (e.path().extension() == ".cpp") files.push_back(e.path());
      const std::string cmake = read_text(src / "CMakeLists.txt");
      EXPECT_TRUE(cmake.find("pihyst_add_library(" + name + " ") != std::string::npos ||
                  cmake.find("add_library(pihyst_" + name + " ") != std::string::npos)
          << "src/" << name << "/CMakeLists.txt does not define pihyst::" << name;
    }
    for (const auto& f : files) {
      const auto ns = namespaces_of(f);
      EXPECT_FALSE(ns.empty()) << f << " opens no pihyst namespace";
      for (const auto& n : ns)
        EXPECT_TRUE(n == "pihyst::" + name || n.rfind("pihyst::" + name + "::", 0) == 0)
            << f << " opens namespace " << n << ", not pihyst::" << name;
    }
  }

  // The core's root headers are namespace pihyst (or its own sub-namespaces, such as
  // pihyst::paper), never a library's.
  for (const auto& e : fs::directory_iterator(kSource / "include/pihyst")) {
    if (e.path().extension() != ".hpp") continue;
    for (const auto& n : namespaces_of(e.path()))
      EXPECT_FALSE(rows.count(n.substr(n.find("::") == std::string::npos ? n.size() : n.find("::") + 2)))
          << e.path() << " opens " << n << ", a library's namespace";
  }
}

}  // namespace
