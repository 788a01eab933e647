// The bad-input corpus (tests/data/bad/cases.json, rendered as the table of docs/robustness.md):
// one CTest per row. A row prepares its input from the small fixture session and dataset, the
// committed files in tests/data/bad/ and the setup steps below, runs one real tool under a
// timeout, and checks the exit code, the message, and that nothing was lost (`intact` paths hash
// the same before and after; `kill_at` kills the run at those fractions of a whole run's time and
// checks them each time).
#include <fcntl.h>
#include <gtest/gtest.h>
#include <signal.h>
#include <spawn.h>
#include <sys/file.h>
#include <sys/stat.h>
#include <sys/wait.h>
#include <unistd.h>

#include <chrono>
#include <cmath>
#include <fstream>
#include <map>
#include <nlohmann/json.hpp>
#include <random>
#include <regex>
#include <set>
#include <thread>

#include "libavd/core/hash.h"
#include "libavd/core/paths.h"
#include "libavd/dataset/h5.h"
#include "support/test_support.h"

extern char** environ;

namespace avd {
namespace {

using nlohmann::json;
namespace fs = std::filesystem;

struct Case {
  json row;
  std::string id;
};

// gtest shows a row by its id (in test names and failures), not as bytes.
void PrintTo(const Case& c, std::ostream* os) { *os << c.id; }

std::vector<Case> LoadCases() {
  const json doc = json::parse(ReadFile(test::DataPath("bad/cases.json")));
  std::vector<Case> out;
  for (const json& r : doc["cases"]) out.push_back({r, r["id"].get<std::string>()});
  return out;
}

std::string Replace(std::string s, const std::string& from, const std::string& to) {
  for (size_t at = s.find(from); at != std::string::npos; at = s.find(from, at + to.size()))
    s.replace(at, from.size(), to);
  return s;
}

// What every hash of a path tree is: file contents by relative name (a folder), or the file.
std::map<std::string, std::string> Tree(const fs::path& p) {
  std::map<std::string, std::string> h;
  std::error_code ec;
  if (fs::is_regular_file(p, ec)) {
    h["."] = Sha256File(p);
  } else if (fs::is_directory(p, ec)) {
    for (const auto& e : fs::recursive_directory_iterator(p)) {
      if (e.is_regular_file()) h[fs::relative(e.path(), p).string()] = Sha256File(e.path());
    }
  } else {
    h["."] = "(absent)";
  }
  return h;
}

class BadInput : public ::testing::TestWithParam<Case> {
 protected:
  void SetUp() override {
    if (test::FixturePath("session2").empty())
      GTEST_SKIP() << "needs the fixture_session2 CTest fixture (run through ctest)";
    ASSERT_TRUE(fs::exists(test::FixturePath("session2") / "session.json"))
        << "the fixture made no session";
    ASSERT_TRUE(fs::exists(test::FixturePath("dataset2") / "dataset.json"))
        << "the fixture made no dataset";
  }

  std::string Expand(const std::string& s) const {
    std::string out = Replace(s, "{dir}", dir.path().string());
    out = Replace(out, "{data}", test::DataPath("").string());
    out = Replace(out, "{fixtures}", test::FixturePath("").string());
    out = Replace(out, "{pid}", std::to_string(::getpid()));
    return out;
  }
  fs::path P(const json& v) const {
    const fs::path p = Expand(v.get<std::string>());
    return p.is_absolute() ? p : dir.path() / p;
  }
  // The shell line that runs a row's command: the suite's tools first on PATH, in `cwd`.
  std::string Line(const std::string& cmd, const std::string& cwd) const {
    return "cd " + test::Quote(cwd) + " && PATH=" + test::Quote(test::ToolPath("").string()) +
           ":$PATH timeout 60 " + Expand(cmd);
  }

  void Setup(const json& step);
  void Flip(const fs::path& file, int count, unsigned seed, double from, double to) const;
  void SetPts(const fs::path& file, const json& value) const;
  void CorruptChunk(const fs::path& file) const;
  void Kill(const json& row, const std::string& cwd);
  pid_t Spawn(const json& row, const std::string& cwd) const;

  test::TempDir dir;
  int lock_fd_ = -1;
};

void BadInput::Flip(const fs::path& file, int count, unsigned seed, double from, double to) const {
  std::string bytes = ReadFile(file);
  std::mt19937 rng(seed);
  const auto lo = static_cast<size_t>(from * static_cast<double>(bytes.size()));
  const auto hi = static_cast<size_t>(to * static_cast<double>(bytes.size()));
  std::uniform_int_distribution<size_t> at(lo, hi - 1);
  std::uniform_int_distribution<int> bit(0, 7);
  for (int k = 0; k < count; ++k) bytes[at(rng)] ^= static_cast<char>(1 << bit(rng));
  std::ofstream(file, std::ios::binary | std::ios::trunc) << bytes;
}

// The first sequence's dataset `name` of a split file (the file stays open with it).
struct FirstDataset {
  dataset::h5::Handle file, dataset;
};
FirstDataset OpenFirst(const fs::path& file, const std::string& name, bool writable) {
  FirstDataset d;
  d.file = dataset::h5::OpenFile(file, writable);
  const dataset::h5::Handle g = dataset::h5::OpenGroup(d.file.get(), "sequences");
  char seq[512] = {};
  H5Lget_name_by_idx(g.get(), ".", H5_INDEX_NAME, H5_ITER_INC, 0, seq, sizeof(seq), H5P_DEFAULT);
  d.dataset = dataset::h5::OpenDataset(g.get(), std::string(seq) + "/" + name);
  return d;
}

// video_pts[frame] of the first sequence of a split file set to `value` (a number or "nan").
void BadInput::SetPts(const fs::path& file, const json& step) const {
  const FirstDataset d = OpenFirst(file, "video_pts", /*writable=*/true);
  std::vector<double> pts(dataset::h5::Dims(d.dataset.get())[0]);
  dataset::h5::ReadAll(d.dataset.get(), H5T_NATIVE_DOUBLE, pts.data());
  const size_t i = step[2].get<size_t>();
  ASSERT_LT(i, pts.size());
  pts[i] = step[3].is_string() ? std::nan("") : step[3].get<double>();
  ASSERT_GE(H5Dwrite(d.dataset.get(), H5T_NATIVE_DOUBLE, H5S_ALL, H5S_ALL, H5P_DEFAULT, pts.data()),
            0);
}

// Flips bytes inside the stored data of the first sequence's fourth video chunk (not in the file's
// metadata): what a bad disk sector does to a dataset.
void BadInput::CorruptChunk(const fs::path& file) const {
  haddr_t addr = 0;
  hsize_t size = 0;
  {
    const FirstDataset d = OpenFirst(file, "video", /*writable=*/false);
    hsize_t offset[4] = {3, 0, 0, 0};
    unsigned mask = 0;
    ASSERT_GE(H5Dget_chunk_info_by_coord(d.dataset.get(), offset, &mask, &addr, &size), 0);
  }
  std::fstream io(file, std::ios::binary | std::ios::in | std::ios::out);
  for (hsize_t k = size / 4; k < size / 4 + 16; ++k) {
    io.seekg(static_cast<std::streamoff>(addr + k));
    const int c = io.get();
    io.seekp(static_cast<std::streamoff>(addr + k));
    io.put(static_cast<char>(c ^ 0x5a));
  }
}

void BadInput::Setup(const json& s) {
  const std::string verb = s[0];
  if (verb == "session" || verb == "dataset") {
    fs::copy(test::FixturePath(verb == "session" ? "session2" : "dataset2"), P(s[1]),
             fs::copy_options::recursive);
  } else if (verb == "copy") {
    fs::create_directories(P(s[2]).parent_path());
    fs::copy(P(s[1]), P(s[2]), fs::copy_options::recursive | fs::copy_options::overwrite_existing);
  } else if (verb == "write") {
    fs::create_directories(P(s[1]).parent_path());
    std::ofstream(P(s[1]), std::ios::binary | std::ios::trunc) << Expand(s[2].get<std::string>());
  } else if (verb == "truncate") {
    const fs::path f = P(s[1]);
    fs::resize_file(
        f, static_cast<uintmax_t>(s[2].get<double>() * static_cast<double>(fs::file_size(f))));
  } else if (verb == "flip") {
    Flip(P(s[1]), s[2], s[3], s.size() > 4 ? s[4].get<double>() : 0.2,
         s.size() > 5 ? s[5].get<double>() : 0.8);
  } else if (verb == "mkfifo") {
    ASSERT_EQ(::mkfifo(P(s[1]).c_str(), 0644), 0);
  } else if (verb == "mkdir") {
    fs::create_directories(P(s[1]));
  } else if (verb == "symlink") {
    fs::create_symlink(Expand(s[1].get<std::string>()), P(s[2]));
  } else if (verb == "remove") {
    fs::remove_all(P(s[1]));
  } else if (verb == "json-set") {
    json j = json::parse(ReadFile(P(s[1])));
    j[json::json_pointer(s[2].get<std::string>())] = s[3];
    std::ofstream(P(s[1]), std::ios::trunc) << j.dump(2);
  } else if (verb == "json-text") {
    // Replaces one value's JSON text with raw text (what json-set cannot write: 1e400, a string
    // where a number belongs).
    const std::string old = ReadFile(P(s[1]));
    const std::string from = s[2], to = s[3];
    ASSERT_NE(old.find(from), std::string::npos) << from;
    std::ofstream(P(s[1]), std::ios::trunc) << Replace(old, from, to);
  } else if (verb == "patch") {
    // Overwrites bytes at an offset with the given hex ("00000000").
    std::fstream io(P(s[1]), std::ios::binary | std::ios::in | std::ios::out);
    io.seekp(s[2].get<std::streamoff>());
    const std::string hex = s[3];
    for (size_t k = 0; k + 1 < hex.size(); k += 2)
      io.put(static_cast<char>(std::stoi(hex.substr(k, 2), nullptr, 16)));
  } else if (verb == "ffmpeg") {
    std::string line = "cd " + test::Quote(dir.path().string()) + " && ffmpeg -nostdin -v error -y";
    for (size_t k = 1; k < s.size(); ++k)
      line += " " + test::Quote(Expand(s[k].get<std::string>()));
    const auto r = test::RunCommand(line);
    ASSERT_EQ(r.exit_code, 0) << line << "\n" << r.err;
  } else if (verb == "run") {
    const auto r = test::RunCommand(Line(s[1], dir.path().string()));
    ASSERT_EQ(r.exit_code, 0) << s[1] << "\n" << r.err;
  } else if (verb == "h5-pts") {
    SetPts(P(s[1]), s);
  } else if (verb == "h5-corrupt-chunk") {
    CorruptChunk(P(s[1]));
  } else if (verb == "corrupt-first") {
    // Flips bytes in the middle of the first file in a folder whose name ends with s[2].
    std::vector<fs::path> files;
    for (const auto& e : fs::directory_iterator(P(s[1]))) {
      const std::string n = e.path().filename().string();
      if (n.size() >= s[2].get<std::string>().size() && n.ends_with(s[2].get<std::string>()))
        files.push_back(e.path());
    }
    ASSERT_FALSE(files.empty()) << "nothing ending with " << s[2] << " in " << P(s[1]);
    std::sort(files.begin(), files.end());
    Flip(files[0], 64, 1, 0.4, 0.6);
  } else if (verb == "hold-lock") {
    lock_fd_ = ::open(P(s[1]).c_str(), O_RDWR | O_CREAT, 0644);
    ASSERT_GE(lock_fd_, 0);
    ASSERT_EQ(::flock(lock_fd_, LOCK_EX | LOCK_NB), 0);
    const std::string pid = std::to_string(::getpid()) + "\n";
    ASSERT_EQ(::write(lock_fd_, pid.data(), pid.size()), static_cast<ssize_t>(pid.size()));
  } else {
    FAIL() << "unknown setup step " << verb;
  }
}

// Runs the row's command, with the tools first on PATH, in `cwd`; returns its pid.
pid_t BadInput::Spawn(const json& row, const std::string& cwd) const {
  const std::string line = "cd " + test::Quote(cwd) + " && exec " + Expand(row["run"]);
  const char* argv[] = {"/bin/sh", "-c", line.c_str(), nullptr};
  const std::string path_env = "PATH=" + test::ToolPath("").string() + ":" + std::getenv("PATH");
  std::vector<char*> env;
  for (char** e = environ; *e; ++e) {
    if (std::string(*e).rfind("PATH=", 0) != 0) env.push_back(*e);
  }
  env.push_back(const_cast<char*>(path_env.c_str()));
  env.push_back(nullptr);
  // Its stdout (a report) would bury the test's own failure messages in a CI log.
  posix_spawn_file_actions_t actions;
  posix_spawn_file_actions_init(&actions);
  posix_spawn_file_actions_addopen(&actions, 1, "/dev/null", O_WRONLY, 0);
  pid_t pid = 0;
  EXPECT_EQ(posix_spawn(&pid, "/bin/sh", &actions, nullptr, const_cast<char**>(argv), env.data()),
            0);
  posix_spawn_file_actions_destroy(&actions);
  return pid;
}

// The inode at `p` (0 when nothing is there): a tool's commit (a rename or a folder swap) puts a
// new inode there, so a changed inode says the killed run had already committed its result.
ino_t InodeAt(const fs::path& p) {
  struct stat st {};
  return ::stat(p.c_str(), &st) == 0 ? st.st_ino : 0;
}

// File names of a tree, without their hashes.
std::set<std::string> Names(const std::map<std::string, std::string>& tree) {
  std::set<std::string> names;
  for (const auto& [name, hash] : tree) names.insert(name);
  return names;
}

// Kills the command at each of the row's moments, given as fractions of the time a whole run
// takes on this machine (measured first, so the moments fall mid-run on a fast machine, a slow
// one and under the sanitizers alike); the `intact` paths must hash as before each time. A run
// killed after its commit (while it tears down: under the sanitizers the leak check at exit takes
// a while) has replaced the output with a complete new one, which is allowed: then the path holds
// a new inode with the same files, and that tree is what later kills must leave alone.
void BadInput::Kill(const json& row, const std::string& cwd) {
  const auto t0 = std::chrono::steady_clock::now();
  int status = 0;
  const pid_t whole = Spawn(row, cwd);
  ASSERT_GT(whole, 0);
  waitpid(whole, &status, 0);
  ASSERT_TRUE(WIFEXITED(status) && WEXITSTATUS(status) == 0)
      << "the whole run failed: " << row["run"];
  const double run_s = std::chrono::duration<double>(std::chrono::steady_clock::now() - t0).count();
  RecordProperty("whole_run_ms", static_cast<int>(run_s * 1e3));
  // The whole run's output is now the previous result every killed run must leave alone.
  struct Intact {
    fs::path path;
    ino_t inode;
    std::map<std::string, std::string> tree;
  };
  std::vector<Intact> before;
  for (const json& p : row["intact"]) before.push_back({P(p), InodeAt(P(p)), Tree(P(p))});
  int killed = 0;
  for (const json& at : row["kill_at"]) {
    const pid_t pid = Spawn(row, cwd);
    ASSERT_GT(pid, 0);
    std::this_thread::sleep_for(std::chrono::duration<double>(at.get<double>() * run_s));
    if (waitpid(pid, &status, WNOHANG) == pid) break;  // it finished first: later moments would too
    ::kill(pid, SIGKILL);
    waitpid(pid, &status, 0);
    bool committed = false;
    for (Intact& b : before) {
      auto now = Tree(b.path);
      if (InodeAt(b.path) != b.inode) {
        committed = true;
        EXPECT_EQ(Names(now), Names(b.tree))
            << b.path << " was replaced by an incomplete output: killed at " << at << " of "
            << run_s << " s";
        b = {b.path, InodeAt(b.path), std::move(now)};
      } else {
        EXPECT_EQ(now, b.tree) << b.path << " changed: killed at " << at << " of " << run_s << " s";
      }
    }
    if (!committed) ++killed;
  }
  EXPECT_GE(killed, 2) << "the run ended before it could be killed twice: make the input bigger";
}

TEST_P(BadInput, Holds) {
  const json& row = GetParam().row;
  for (const json& step : row.value("setup", json::array())) {
    ASSERT_NO_FATAL_FAILURE(Setup(step)) << step.dump();
  }
  const std::string cwd = row.contains("cwd") ? P(row["cwd"]).string() : dir.path().string();
  if (row.contains("kill_at")) {
    Kill(row, cwd);
    // The next run completes the work and clears what the killed ones left.
    if (row.contains("then")) {
      const auto r = test::RunCommand(Line(row["then"], cwd));
      EXPECT_EQ(r.exit_code, 0) << row["then"] << "\n" << r.err;
    }
  } else {
    std::vector<std::pair<fs::path, std::map<std::string, std::string>>> before;
    for (const json& p : row.value("intact", json::array())) before.emplace_back(P(p), Tree(P(p)));
    const auto r = test::RunCommand(Line(row["run"], cwd));
    RecordProperty("exit_code", r.exit_code);
    RecordProperty("stderr", r.err.substr(0, 2000));
    EXPECT_EQ(r.exit_code, row["exit"].get<int>())
        << row["run"] << "\nstdout: " << r.out << "\nstderr: " << r.err;
    auto has = [&](const std::string& text, const json& want, const char* stream) {
      for (const json& w : want.is_array() ? want : json::array({want})) {
        EXPECT_NE(text.find(Expand(w)), std::string::npos)
            << stream << " lacks: " << Expand(w) << "\n"
            << stream << ": " << text;
      }
    };
    if (row.contains("stderr")) has(r.err, row["stderr"], "stderr");
    if (row.contains("stdout")) has(r.out, row["stdout"], "stdout");
    EXPECT_EQ(r.err.find("internal error"), std::string::npos) << r.err;
    EXPECT_EQ(r.err.find("HDF5-DIAG"), std::string::npos) << "HDF5 printed its own error stack:\n"
                                                          << r.err;
    for (const auto& [path, tree] : before) EXPECT_EQ(Tree(path), tree) << path << " was changed";
    for (const json& p : row.value("absent", json::array())) EXPECT_FALSE(fs::exists(P(p))) << P(p);
    for (const json& c : row.value("json", json::array())) {
      const json j = json::parse(ReadFile(P(c[0])));
      const json::json_pointer ptr(c[1].get<std::string>());
      ASSERT_TRUE(j.contains(ptr)) << P(c[0]) << " has no " << c[1];
      EXPECT_NE(j.at(ptr).dump().find(c[2].get<std::string>()), std::string::npos)
          << c[1] << " = " << j.at(ptr).dump();
    }
  }
  // No stage or temporary file of the run is left beside its output.
  for (const auto& e : fs::recursive_directory_iterator(dir.path())) {
    const std::string n = e.path().filename().string();
    EXPECT_EQ(n.find(".partial-"), std::string::npos) << e.path();
    EXPECT_EQ(n.find(".tmp-"), std::string::npos) << e.path();
  }
  if (lock_fd_ >= 0) ::close(lock_fd_);
}

std::string RowName(const ::testing::TestParamInfo<Case>& info) {
  std::string n = info.param.id;
  for (char& c : n) {
    if (!std::isalnum(static_cast<unsigned char>(c))) c = '_';
  }
  return n;
}

INSTANTIATE_TEST_SUITE_P(Corpus, BadInput, ::testing::ValuesIn(LoadCases()), RowName);

}  // namespace
}  // namespace avd
