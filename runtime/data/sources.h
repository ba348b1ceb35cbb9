// Motion files from a folder (searched recursively, in name order) or from a tar archive
// (.tar.xz, .tar.gz, .tar, read with libarchive without unpacking), one at a time.
#pragma once

#include <functional>
#include <span>
#include <string>
#include <string_view>
#include <vector>

#include "core/status.h"

namespace fusion::data {

struct SourceFile {
  std::string member;   // path inside the folder or archive ("cup1/leftHand.bvh")
  std::string display;  // for messages: "/path/x.tar.xz:cup1/leftHand.bvh" or the file's path
  std::string content;  // the file's bytes
};

// Calls `visit` for each file whose name ends with one of `suffixes` (case-insensitive); stops at
// and returns the first error `visit` returns. Fails with a clear message when `path` is missing
// or is neither a folder nor a readable archive.
Status for_each_source_file(const std::string& path, std::span<const std::string_view> suffixes,
                            const std::function<Status(SourceFile&&)>& visit);

// The members for_each_source_file() would visit, in its order, without reading their contents.
Result<std::vector<std::string>> list_source_files(const std::string& path,
                                                   std::span<const std::string_view> suffixes);

// `count` of `members` spread evenly over them (all of them when count <= 0 or >= their number).
std::vector<std::string> spread_evenly(const std::vector<std::string>& members, int count);

// What a source is and under which licence, from what it contains: the Bandai-Namco and ManipNet
// captures are recognised by their file names, anything else by a LICENSE file when it has one.
struct SourceInfo {
  std::string dataset;  // "Bandai-Namco-Research-Motiondataset-2", "ManipNet", or "unknown"
  std::string licence;  // "CC BY-NC 4.0", or the first line of its LICENSE, or "unknown"
};
SourceInfo identify_source(std::string_view first_member, std::string_view licence_text);

// The first non-empty line of a text.
std::string first_line(std::string_view text);

}  // namespace fusion::data
