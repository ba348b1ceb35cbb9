#include "data/sources.h"

#if FUSION_HAVE_LIBARCHIVE
#include <archive.h>
#include <archive_entry.h>
#endif

#include <algorithm>
#include <cctype>
#include <filesystem>
#include <fstream>
#include <memory>
#include <sstream>
#include <vector>

#include "core/strings.h"

namespace fusion::data {
namespace {

namespace fs = std::filesystem;

std::string lower(std::string_view s) {
  std::string out(s);
  for (char& c : out) c = static_cast<char>(std::tolower(static_cast<unsigned char>(c)));
  return out;
}

bool wanted(std::string_view name, std::span<const std::string_view> suffixes) {
  const std::string n = lower(name);
  for (std::string_view s : suffixes)
    if (n.ends_with(lower(s))) return true;
  return false;
}

bool is_archive(const std::string& path) {
  const std::string n = lower(path);
  return n.ends_with(".tar.xz") || n.ends_with(".txz") || n.ends_with(".tar.gz") ||
         n.ends_with(".tgz") || n.ends_with(".tar");
}

#if !FUSION_HAVE_LIBARCHIVE
// Without libarchive (the device machine's build) an archive is refused with what to do instead.
Status no_archives(const std::string& path) {
  return Status::error(ErrorCode::kUnsupported,
                       cat("'", path, "': this build reads folders only (it has no libarchive): ",
                           "unpack the archive and give its folder"));
}
#else
struct ArchiveCloser {
  void operator()(archive* a) const { archive_read_free(a); }
};

using ArchivePtr = std::unique_ptr<archive, ArchiveCloser>;

Result<ArchivePtr> open_archive(const std::string& path) {
  ArchivePtr a(archive_read_new());
  archive_read_support_filter_all(a.get());
  archive_read_support_format_tar(a.get());
  if (archive_read_open_filename(a.get(), path.c_str(), 1 << 20) != ARCHIVE_OK) {
    return Status::error(ErrorCode::kIoError,
                         cat("'", path, "': cannot open archive: ", archive_error_string(a.get())));
  }
  return a;
}

// The next regular file among `suffixes`, its member name in *member; false at the end.
Result<bool> next_member(archive* a, const std::string& path,
                         std::span<const std::string_view> suffixes, std::string* member,
                         archive_entry** entry) {
  while (true) {
    const int r = archive_read_next_header(a, entry);
    if (r == ARCHIVE_EOF) return false;
    if (r != ARCHIVE_OK && r != ARCHIVE_WARN) {
      return Status::error(ErrorCode::kIoError,
                           cat("'", path, "': corrupt archive: ", archive_error_string(a)));
    }
    if (archive_entry_filetype(*entry) != AE_IFREG) continue;
    *member = archive_entry_pathname(*entry);
    if (member->starts_with("./")) member->erase(0, 2);
    if (wanted(fs::path(*member).filename().string(), suffixes)) return true;
  }
}
#endif

}  // namespace

Status for_each_source_file(const std::string& path, std::span<const std::string_view> suffixes,
                            const std::function<Status(SourceFile&&)>& visit) {
  std::error_code ec;
  if (!fs::exists(path, ec)) {
    return Status::error(ErrorCode::kNotFound,
                         cat("'", path, "': no such file or folder (give a folder of motion ",
                             "files or a .tar.xz of them)"));
  }
  if (fs::is_directory(path, ec)) {
    std::vector<fs::path> files;
    for (auto it = fs::recursive_directory_iterator(path, ec);
         it != fs::recursive_directory_iterator(); it.increment(ec)) {
      if (ec) break;
      if (it->is_regular_file() && wanted(it->path().filename().string(), suffixes))
        files.push_back(it->path());
    }
    if (ec) return Status::error(ErrorCode::kIoError, cat("'", path, "': ", ec.message()));
    std::sort(files.begin(), files.end());
    for (const auto& file : files) {
      std::ifstream in(file, std::ios::binary);
      if (!in) return Status::error(ErrorCode::kIoError, cat("'", file.string(), "': cannot open"));
      std::ostringstream buffer;
      buffer << in.rdbuf();
      SourceFile source{fs::relative(file, path).string(), file.string(), buffer.str()};
      FUSION_RETURN_IF_ERROR(visit(std::move(source)));
    }
    return ok_status();
  }
  if (!is_archive(path)) {
    return Status::error(ErrorCode::kInvalidArgument,
                         cat("'", path, "': not a folder or a .tar.xz/.tar.gz/.tar archive"));
  }
#if !FUSION_HAVE_LIBARCHIVE
  return no_archives(path);
#else
  FUSION_ASSIGN_OR_RETURN(ArchivePtr a, open_archive(path));
  archive_entry* entry = nullptr;
  std::string member;
  while (true) {
    FUSION_ASSIGN_OR_RETURN(const bool more, next_member(a.get(), path, suffixes, &member, &entry));
    if (!more) break;
    std::string content;
    const la_int64_t size = archive_entry_size(entry);
    if (size > 0) content.reserve(static_cast<size_t>(size));
    char buffer[1 << 16];
    while (true) {
      const la_ssize_t n = archive_read_data(a.get(), buffer, sizeof buffer);
      if (n < 0) {
        return Status::error(
            ErrorCode::kIoError,
            cat("'", path, ":", member, "': read failed: ", archive_error_string(a.get())));
      }
      if (n == 0) break;
      content.append(buffer, static_cast<size_t>(n));
    }
    SourceFile source{member, cat(path, ":", member), std::move(content)};
    FUSION_RETURN_IF_ERROR(visit(std::move(source)));
  }
  return ok_status();
#endif
}

Result<std::vector<std::string>> list_source_files(const std::string& path,
                                                   std::span<const std::string_view> suffixes) {
  std::vector<std::string> members;
  std::error_code ec;
  if (fs::is_directory(path, ec)) {
    FUSION_RETURN_IF_ERROR(for_each_source_file(path, suffixes, [&](SourceFile&& f) {
      members.push_back(std::move(f.member));
      return ok_status();
    }));
    return members;
  }
  if (!fs::exists(path, ec) || !is_archive(path)) {
    // Let the reader give its message.
    FUSION_RETURN_IF_ERROR(
        for_each_source_file(path, suffixes, [](SourceFile&&) { return ok_status(); }));
  }
#if !FUSION_HAVE_LIBARCHIVE
  return no_archives(path);
#else
  FUSION_ASSIGN_OR_RETURN(ArchivePtr a, open_archive(path));
  archive_entry* entry = nullptr;
  std::string member;
  while (true) {
    FUSION_ASSIGN_OR_RETURN(const bool more, next_member(a.get(), path, suffixes, &member, &entry));
    if (!more) break;
    members.push_back(member);
    archive_read_data_skip(a.get());
  }
  return members;
#endif
}

std::vector<std::string> spread_evenly(const std::vector<std::string>& members, int count) {
  if (count <= 0 || static_cast<size_t>(count) >= members.size()) return members;
  std::vector<std::string> out;
  for (int i = 0; i < count; ++i)
    out.push_back(members[static_cast<size_t>(i) * members.size() / static_cast<size_t>(count)]);
  return out;
}

std::string first_line(std::string_view text) {
  std::istringstream in{std::string(text)};
  for (std::string line; std::getline(in, line);) {
    const auto b = line.find_first_not_of(" \t\r");
    if (b == std::string::npos) continue;
    const auto e = line.find_last_not_of(" \t\r");
    return line.substr(b, e - b + 1);
  }
  return "";
}

SourceInfo identify_source(std::string_view first_member, std::string_view licence_text) {
  const std::string licence = first_line(licence_text);
  SourceInfo info{"unknown", licence.empty() ? "unknown" : licence};
  const std::string member = lower(first_member);
  const bool bandai = member.find("dataset-2_") != std::string::npos;
  const bool manipnet = member.ends_with("lefthand.bvh") || member.ends_with("righthand.bvh");
  if (bandai) info.dataset = "Bandai-Namco-Research-Motiondataset-2";
  if (manipnet) info.dataset = "ManipNet (Zhang et al., SIGGRAPH 2021)";
  // Both are published under CC BY-NC 4.0 (../shared/data/README.md); the Bandai-Namco archive
  // carries the licence text itself.
  if ((bandai || manipnet) &&
      (licence.empty() || licence.find("Attribution-NonCommercial 4.0") != std::string::npos))
    info.licence = "CC BY-NC 4.0";
  return info;
}

}  // namespace fusion::data
