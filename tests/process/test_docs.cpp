// The tables docs/ffctl.md lists (configuration keys, summary keys, trace flags) against
// what ffctl itself lists (--list-config-keys, --list-summary-keys, --list-trace-flags),
// the model-file keys docs/model-file.md shows against the keys the loader accepts, and
// the documented command-line options against the programs' --help, and the code's
// citations of math.md against its sections:
// a key added, renamed or removed in the code fails here until the documentation follows.
#include <gtest/gtest.h>

#include <cstdio>
#include <filesystem>
#include <memory>
#include <regex>
#include <set>
#include <sstream>
#include <string>
#include <vector>

#include "process_support.hpp"

namespace {

const std::string kSource = PIHYST_SOURCE_DIR;

// stdout of a command line.
std::string output_of(const std::string& cmd) {
  std::unique_ptr<FILE, int (*)(FILE*)> p(::popen(cmd.c_str(), "r"), ::pclose);
  std::string out;
  if (!p) return out;
  char buf[4096];
  std::size_t n = 0;
  while ((n = std::fread(buf, 1, sizeof buf, p.get())) > 0) out.append(buf, n);
  return out;
}

std::vector<std::string> split(const std::string& s, char sep) {
  std::vector<std::string> parts;
  std::string cur;
  for (char ch : s) {
    if (ch == sep) {
      parts.push_back(cur);
      cur.clear();
    } else {
      cur += ch;
    }
  }
  parts.push_back(cur);
  return parts;
}

std::string trim(const std::string& s) {
  const auto b = s.find_first_not_of(" \t");
  if (b == std::string::npos) return "";
  const auto e = s.find_last_not_of(" \t");
  return s.substr(b, e - b + 1);
}

// Without the backticks a cell's code is written in.
std::string unquote(std::string s) {
  s = trim(s);
  if (s.size() >= 2 && s.front() == '`' && s.back() == '`') s = s.substr(1, s.size() - 2);
  return s;
}

// The rows (cells, trimmed) of the Markdown table whose header row is `header` exactly.
std::vector<std::vector<std::string>> table(const std::string& markdown, const std::string& header) {
  std::vector<std::vector<std::string>> rows;
  std::istringstream in(markdown);
  std::string line;
  bool inside = false, seen = false;
  while (std::getline(in, line)) {
    if (!inside) {
      if (line == header) inside = seen = true;
      continue;
    }
    if (line.rfind("|---", 0) == 0) continue;
    if (line.empty() || line[0] != '|') break;
    auto cells = split(line.substr(1, line.size() - (line.back() == '|' ? 2 : 1)), '|');
    for (auto& c : cells) c = trim(c);
    rows.push_back(cells);
  }
  EXPECT_TRUE(seen) << "no table with the header " << header;
  return rows;
}

std::string listed(const std::set<std::string>& s) {
  std::string out;
  for (const auto& v : s) out += "\n  " + v;
  return out;
}

// Compares two sets and names what only one of them has.
void expect_same(const std::set<std::string>& docs, const std::set<std::string>& code, const std::string& what) {
  std::set<std::string> missing, extra;
  for (const auto& c : code)
    if (!docs.count(c)) missing.insert(c);
  for (const auto& d : docs)
    if (!code.count(d)) extra.insert(d);
  EXPECT_TRUE(missing.empty()) << what << ": in the code, not in the docs:" << listed(missing);
  EXPECT_TRUE(extra.empty()) << what << ": in the docs, not in the code:" << listed(extra);
}

const std::string& ffctl_md() {
  static const std::string s = pihyst::test::slurp(kSource + "/docs/ffctl.md");
  return s;
}

std::vector<std::string> lines_of(const std::string& text) {
  std::vector<std::string> out;
  std::istringstream in(text);
  std::string line;
  while (std::getline(in, line))
    if (!line.empty()) out.push_back(line);
  return out;
}

// name, type and condition of every configuration key: "name | type | when".
TEST(Docs, ConfigKeyTableMatchesTheCode) {
  std::set<std::string> code, docs;
  const auto lines = lines_of(output_of(pihyst::test::q(PIHYST_FFCTL) + " --list-config-keys"));
  ASSERT_GT(lines.size(), 50u) << "ffctl --list-config-keys printed too little";
  for (const auto& l : lines) {
    const auto f = split(l, '\t');
    ASSERT_EQ(f.size(), 3u) << l;
    code.insert(f[0] + " | " + f[1] + " | " + f[2]);
  }
  for (const auto& row : table(ffctl_md(), "| key | type | when | default, meaning |")) {
    ASSERT_GE(row.size(), 3u);
    docs.insert(unquote(row[0]) + " | " + row[1] + " | " + row[2]);
  }
  expect_same(docs, code, "configuration keys (docs/ffctl.md)");
}

TEST(Docs, SummaryKeyTableMatchesTheCode) {
  std::set<std::string> code, docs;
  for (const auto& l : lines_of(output_of(pihyst::test::q(PIHYST_FFCTL) + " --list-summary-keys"))) code.insert(l);
  ASSERT_GT(code.size(), 20u) << "ffctl --list-summary-keys printed too little";
  for (const auto& row : table(ffctl_md(), "| key | meaning |")) docs.insert(unquote(row.at(0)));
  expect_same(docs, code, "summary keys (docs/ffctl.md)");
}

// bit, value and name of every trace flag, in bit order.
TEST(Docs, TraceFlagTableMatchesTheCode) {
  std::vector<std::string> code, docs;
  for (const auto& l : lines_of(output_of(pihyst::test::q(PIHYST_FFCTL) + " --list-trace-flags"))) {
    const auto f = split(l, '\t');
    ASSERT_EQ(f.size(), 3u) << l;
    code.push_back(f[0] + " " + f[1] + " " + f[2]);
  }
  ASSERT_GT(code.size(), 10u) << "ffctl --list-trace-flags printed too little";
  for (const auto& row : table(ffctl_md(), "| bit | value | name | set when |"))
    docs.push_back(row.at(0) + " " + row.at(1) + " " + unquote(row.at(2)));
  EXPECT_EQ(docs, code) << "the trace-flag table of docs/ffctl.md";
}

// The keys in docs/model-file.md's TOML examples ("section.key"), against the loader's
// lists of allowed keys (src/io/model_file.cpp: refuse_unknown_keys(table, source, "prefix.",
// {...})), which are what it accepts.
// The keys a loader refuses others than (its refuse_unknown_keys lists, with their prefixes).
std::set<std::string> loader_keys(const std::string& file) {
  std::set<std::string> code;
  const std::string src = pihyst::test::slurp(kSource + file);
  const std::regex call(R"re(refuse_unknown_keys\(\s*\w+\s*,\s*\w+\s*,\s*"([a-z_.]*)"\s*,\s*\{([^}]*)\})re");
  const std::regex word("\"([a-z_]+)\"");
  for (std::sregex_iterator it(src.begin(), src.end(), call), end; it != end; ++it) {
    const std::string prefix = (*it)[1], keys = (*it)[2];
    for (std::sregex_iterator k(keys.begin(), keys.end(), word); k != end; ++k) code.insert(prefix + (*k)[1].str());
  }
  return code;
}

// The keys of the ```toml blocks of a Markdown text (a [table] or [[array]] header is a key).
std::set<std::string> toml_block_keys(const std::string& md) {
  std::set<std::string> docs;
  std::istringstream in(md);
  std::string line, section;
  bool toml = false;
  const std::regex header(R"(^\[\[?([a-z_.]+)\]\]?)"), key(R"(^([a-z_]+)\s*=)");
  std::smatch m;
  while (std::getline(in, line)) {
    if (line.rfind("```", 0) == 0) {
      toml = line == "```toml";
      section.clear();
      continue;
    }
    if (!toml) continue;
    if (std::regex_search(line, m, header)) {
      section = m[1];
      docs.insert(section);  // a section is a key of the top level
    } else if (std::regex_search(line, m, key)) {
      docs.insert(section.empty() ? m[1].str() : section + "." + m[1].str());
    }
  }
  return docs;
}

// docs/model-file.md: the model file's keys, then (its "Many axes" section) the coupled model file's.
TEST(Docs, ModelFileKeysMatchTheLoader) {
  const std::set<std::string> code = loader_keys("/src/io/model_file.cpp");
  ASSERT_GT(code.size(), 15u) << "the loader's key lists were not found in src/io/model_file.cpp";
  const std::string md = pihyst::test::slurp(kSource + "/docs/model-file.md");
  const std::size_t coupled = md.find("## Many axes: the coupled model file");
  ASSERT_NE(coupled, std::string::npos) << "docs/model-file.md: no section on the coupled model file";
  expect_same(toml_block_keys(md.substr(0, coupled)), code, "model-file keys (docs/model-file.md)");
  expect_same(toml_block_keys(md.substr(coupled)), loader_keys("/src/io/coupled_model_file.cpp"),
              "coupled model-file keys (docs/model-file.md \"Many axes\")");
}

// The options a --help lists (its "Options:" lines), without --help.
std::set<std::string> help_options(const std::string& cmd) {
  std::set<std::string> out;
  const std::string help = output_of(cmd + " --help");
  const std::regex opt(R"(^\s+(?:-[a-z],)?(--[a-z][a-z-]*))");
  std::smatch m;
  for (const auto& line : lines_of(help))
    if (std::regex_search(line, m, opt) && m[1] != "--help") out.insert(m[1]);
  return out;
}

// The --options in `text`.
std::set<std::string> options_in(const std::string& text) {
  std::set<std::string> out;
  const std::regex opt(R"(--[a-z][a-z-]*)");
  for (std::sregex_iterator it(text.begin(), text.end(), opt), end; it != end; ++it) out.insert(it->str());
  return out;
}

// The usage lines of `command` in the first ```sh block of `markdown`: the lines that
// start with it, and the indented lines that continue them.
std::string usage_of(const std::string& markdown, const std::string& command) {
  std::string out;
  std::istringstream in(markdown);
  std::string line;
  bool block = false, inside = false, done = false;
  while (!done && std::getline(in, line)) {
    if (line.rfind("```", 0) == 0) {
      if (block) done = true;
      block = line == "```sh";
      continue;
    }
    if (!block) continue;
    if (line.rfind(command + " ", 0) == 0) inside = true;
    else if (line.empty() || line[0] != ' ') inside = false;
    if (inside) out += line.substr(0, line.find('#')) + "\n";  // without the comment
  }
  return out;
}

// docs/cli.md's usage block and docs/ffctl.md's (ffctl) and ffcan-sim paragraph against
// the programs' --help.
TEST(Docs, CommandLineOptionsMatchTheHelp) {
  const std::string cli = pihyst::test::slurp(kSource + "/docs/cli.md");
  for (const char* sub : {"repro", "plan", "simulate", "validate", "info", "identify"})
    expect_same(options_in(usage_of(cli, std::string("pihyst ") + sub)),
                help_options(pihyst::test::q(PIHYST_CLI) + " " + sub), std::string("pihyst ") + sub + " (docs/cli.md)");
  expect_same(options_in(usage_of(ffctl_md(), "ffctl")), help_options(pihyst::test::q(PIHYST_FFCTL)),
              "ffctl (docs/ffctl.md)");
  const auto at = ffctl_md().find("`ffcan-sim` reads");
  ASSERT_NE(at, std::string::npos) << "docs/ffctl.md: no paragraph on ffcan-sim's options";
  const std::string para = ffctl_md().substr(at, ffctl_md().find("\n\n", at) - at);
  expect_same(options_in(para), help_options(pihyst::test::q(PIHYST_FFCAN_SIM)), "ffcan-sim (docs/ffctl.md)");
}

// Every "math.md §N" (or §N.M) the code cites names a section docs/math.md has.
TEST(Docs, MathCitationsNameSectionsOfMathMd) {
  const std::string math = pihyst::test::slurp(kSource + "/docs/math.md");
  std::set<std::string> sections;
  const std::regex heading(R"((?:^## |^\*\*)§([0-9]+(?:\.[0-9]+)?) )");
  for (const auto& line : lines_of(math)) {
    std::smatch m;
    if (std::regex_search(line, m, heading)) sections.insert(m[1]);
  }
  ASSERT_GT(sections.size(), 20u) << "docs/math.md: no numbered sections found";
  const std::regex cite(R"(math\.md §([0-9]+(?:\.[0-9]+)?))");
  std::size_t citations = 0;
  for (const char* dir : {"include", "src", "apps", "tests", "bench"})
    for (const auto& e : std::filesystem::recursive_directory_iterator(kSource + "/" + dir)) {
      const std::string ext = e.path().extension().string();
      if (!e.is_regular_file() || (ext != ".hpp" && ext != ".cpp" && ext != ".h")) continue;
      const std::string text = pihyst::test::slurp(e.path().string());
      for (std::sregex_iterator it(text.begin(), text.end(), cite), end; it != end; ++it, ++citations)
        EXPECT_TRUE(sections.count((*it)[1])) << e.path().string() << " cites math.md §" << (*it)[1]
                                              << ", which docs/math.md does not have";
    }
  EXPECT_GT(citations, 10u);
}

}  // namespace
