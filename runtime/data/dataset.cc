#include "data/dataset.h"

#include <fcntl.h>
#include <sys/mman.h>
#include <sys/stat.h>
#include <unistd.h>

#include <fstream>
#include <nlohmann/json.hpp>

#include "core/strings.h"

namespace fusion::data {

// A read-only file mapping, unmapped on destruction.
struct Dataset::Mapping {
  void* address = nullptr;
  size_t size = 0;
  ~Mapping() {
    if (address != nullptr) munmap(address, size);
  }
};

Result<Dataset> Dataset::open(const std::string& dir) {
  const std::string header_path = dir + "/dataset.json";
  std::ifstream in(header_path);
  if (!in) {
    return Status::error(ErrorCode::kNotFound,
                         cat("'", header_path, "': cannot open (run fusion-data prepare first)"));
  }
  nlohmann::json header;
  try {
    header = nlohmann::json::parse(in);
  } catch (const nlohmann::json::parse_error& e) {
    return Status::error(ErrorCode::kParseError, cat(header_path, ": ", e.what()));
  }
  Dataset d;
  d.dir_ = dir;
  try {
    if (header.at("format").get<std::string>() != "fusion-dataset" ||
        header.at("version").get<int>() != kDatasetFormatVersion) {
      return Status::error(
          ErrorCode::kUnsupported,
          cat(header_path, ": not a fusion-dataset version ", kDatasetFormatVersion,
              " (an older layout: prepare it again with this build's fusion-data)"));
    }
    d.frames_ = header.at("window").at("frames").get<int>();
    d.feature_dim_ = header.at("window").at("feature_dim").get<int>();
    d.fps_ = header.at("window").at("fps").get<double>();
    for (std::string_view name : kSplitNames) {
      const auto& s = header.at("splits").at(std::string(name));
      Split split;
      split.name = name;
      split.windows = s.at("windows").get<int64_t>();
      if (s.contains("partial")) {
        for (const auto& p : s.at("partial")) {
          Split::Partial part{p.at(0).get<int>(), p.at(1).get<int>()};
          if (part.first < 0 || part.count < 2 || part.first + part.count > d.frames_) {
            return Status::error(
                ErrorCode::kInvalidArgument,
                cat(header_path, ": splits.", name, ".partial[", split.partial.size(),
                    "]: frames [", part.first, ", ", part.first + part.count,
                    ") are not within a window of ", d.frames_));
          }
          split.partial.push_back(part);
        }
      }
      const int64_t stored = split.windows + static_cast<int64_t>(split.partial.size());
      const std::string file = dir + "/" + s.at("file").get<std::string>();
      const int64_t bytes = stored * d.frames_ * d.feature_dim_ * 4;
      if (stored > 0) {
        const int fd = ::open(file.c_str(), O_RDONLY);
        if (fd < 0) return Status::error(ErrorCode::kNotFound, cat("'", file, "': cannot open"));
        struct stat st {};
        fstat(fd, &st);
        if (st.st_size != bytes) {
          ::close(fd);
          return Status::error(ErrorCode::kInvalidArgument,
                               cat("'", file, "': ", st.st_size, " bytes, expected ", bytes, " (",
                                   stored, " windows of ", d.frames_, " x ", d.feature_dim_,
                                   " float32) as dataset.json says"));
        }
        auto mapping = std::make_shared<Mapping>();
        mapping->size = static_cast<size_t>(bytes);
        mapping->address = mmap(nullptr, mapping->size, PROT_READ, MAP_PRIVATE, fd, 0);
        ::close(fd);
        if (mapping->address == MAP_FAILED) {
          mapping->address = nullptr;
          return Status::error(ErrorCode::kIoError, cat("'", file, "': cannot map"));
        }
        split.data = static_cast<const float*>(mapping->address);
        d.mappings_.push_back(std::move(mapping));
      }
      d.splits_.push_back(split);
    }
  } catch (const nlohmann::json::exception& e) {
    return Status::error(ErrorCode::kParseError, cat(header_path, ": ", e.what()));
  }
  return d;
}

Result<const Dataset::Split*> Dataset::split(std::string_view name) const {
  for (const auto& s : splits_)
    if (s.name == name) return &s;
  return Status::error(ErrorCode::kNotFound, cat(dir_, ": no split '", name, "'"));
}

}  // namespace fusion::data
