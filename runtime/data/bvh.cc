#include "data/bvh.h"

#include <algorithm>
#include <cerrno>
#include <charconv>
#include <cmath>
#include <fstream>
#include <limits>
#include <sstream>

#include "core/log.h"
#include "core/strings.h"

namespace fusion::data {
namespace {

// Splits text into whitespace-separated tokens, remembering each token's line.
class Tokenizer {
 public:
  Tokenizer(std::string_view text, std::string_view name) : text_(text), name_(name) {}

  bool done() {
    skip_space();
    return pos_ >= text_.size();
  }
  int line() const { return line_; }
  size_t remaining() const { return text_.size() - pos_; }

  std::string_view next() {
    skip_space();
    const size_t start = pos_;
    while (pos_ < text_.size() && !is_space(text_[pos_])) ++pos_;
    token_line_ = line_;
    return text_.substr(start, pos_ - start);
  }
  int token_line() const { return token_line_; }

  // A parse error at the line of the last token read.
  Status error(std::string_view what) const {
    return Status::error(ErrorCode::kParseError, cat(name_, ":", token_line_, ": ", what));
  }

  Status expect(std::string_view want) {
    const std::string_view got = next();
    if (got != want) return error(cat("expected '", want, "', found '", got, "'"));
    return ok_status();
  }

  Result<double> number() {
    const std::string_view token = next();
    double value = 0;
    const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
    if (token.empty() || ec != std::errc() || end != token.data() + token.size() ||
        !std::isfinite(value)) {
      return error(token.empty() ? std::string("expected a number, found end of file")
                                 : cat("expected a number, found '", token, "'"));
    }
    return value;
  }

  Result<long> integer() {
    const std::string_view token = next();
    long value = 0;
    const auto [end, ec] = std::from_chars(token.data(), token.data() + token.size(), value);
    if (token.empty() || ec != std::errc() || end != token.data() + token.size()) {
      return error(cat("expected an integer, found '", token, "'"));
    }
    return value;
  }

 private:
  static bool is_space(char c) { return c == ' ' || c == '\t' || c == '\r' || c == '\n'; }
  void skip_space() {
    while (pos_ < text_.size() && is_space(text_[pos_])) {
      if (text_[pos_] == '\n') ++line_;
      ++pos_;
    }
  }

  std::string_view text_;
  std::string_view name_;
  size_t pos_ = 0;
  int line_ = 1;
  int token_line_ = 1;
};

Result<BvhChannel> parse_channel(Tokenizer& tokens) {
  const std::string_view token = tokens.next();
  static constexpr std::pair<std::string_view, BvhChannel> kNames[] = {
      {"Xposition", BvhChannel::kXposition}, {"Yposition", BvhChannel::kYposition},
      {"Zposition", BvhChannel::kZposition}, {"Xrotation", BvhChannel::kXrotation},
      {"Yrotation", BvhChannel::kYrotation}, {"Zrotation", BvhChannel::kZrotation}};
  for (const auto& [name, channel] : kNames)
    if (token == name) return channel;
  return tokens.error(cat("unknown channel '", token, "'"));
}

}  // namespace

Result<BvhMotion> BvhMotion::read(const std::string& path) {
  std::ifstream file(path, std::ios::binary);
  if (!file) return Status::error(ErrorCode::kNotFound, cat("'", path, "': cannot open"));
  std::stringstream buffer;
  buffer << file.rdbuf();
  return parse(buffer.str(), path);
}

Result<BvhMotion> BvhMotion::parse(std::string_view text, std::string_view name) {
  Tokenizer tokens(text, name);
  BvhMotion motion;
  FUSION_RETURN_IF_ERROR(tokens.expect("HIERARCHY"));

  // Hierarchy: a stack of open joints; each '{' opens the joint just declared.
  std::vector<int> stack;
  int pending = -1;  // joint declared, its '{' not yet seen
  bool saw_root = false;
  while (true) {
    const std::string_view token = tokens.next();
    if (token.empty()) return tokens.error("unexpected end of file in HIERARCHY");
    if (token == "ROOT" || token == "JOINT") {
      if (token == "JOINT" && stack.empty()) return tokens.error("JOINT outside of a ROOT");
      BvhJoint joint;
      joint.name = std::string(tokens.next());
      if (joint.name.empty()) return tokens.error("joint without a name");
      joint.parent = stack.empty() ? -1 : stack.back();
      motion.joints_.push_back(std::move(joint));
      pending = static_cast<int>(motion.joints_.size()) - 1;
      saw_root = true;
    } else if (token == "End") {
      if (stack.empty()) return tokens.error("End Site outside of a joint");
      FUSION_RETURN_IF_ERROR(tokens.expect("Site"));
      BvhJoint joint;
      joint.name = motion.joints_[stack.back()].name + "_end";
      joint.parent = stack.back();
      joint.end_site = true;
      motion.joints_.push_back(std::move(joint));
      pending = static_cast<int>(motion.joints_.size()) - 1;
    } else if (token == "{") {
      if (pending < 0) return tokens.error("'{' without a joint");
      stack.push_back(pending);
      pending = -1;
    } else if (token == "}") {
      if (stack.empty()) return tokens.error("unbalanced '}'");
      stack.pop_back();
    } else if (token == "OFFSET") {
      if (stack.empty()) return tokens.error("OFFSET outside of a joint");
      auto& joint = motion.joints_[stack.back()];
      for (int i = 0; i < 3; ++i) {
        FUSION_ASSIGN_OR_RETURN(joint.offset[i], tokens.number());
      }
    } else if (token == "CHANNELS") {
      if (stack.empty()) return tokens.error("CHANNELS outside of a joint");
      auto& joint = motion.joints_[stack.back()];
      if (joint.end_site) return tokens.error("an End Site has no channels");
      // A second CHANNELS line would leave the joint's first column pointing past its first
      // channels; no exporter writes one. (A first line of 0 channels leaves nothing to point
      // past: a second line then starts the joint's columns afresh.)
      if (!joint.channels.empty())
        return tokens.error(cat("joint '", joint.name, "' has a second CHANNELS line"));
      FUSION_ASSIGN_OR_RETURN(const long count, tokens.integer());
      if (count < 0 || count > 6) return tokens.error(cat("channel count ", count, " not in 0..6"));
      joint.first_channel = motion.num_channels_;
      for (long i = 0; i < count; ++i) {
        FUSION_ASSIGN_OR_RETURN(const BvhChannel channel, parse_channel(tokens));
        joint.channels.push_back(channel);
      }
      motion.num_channels_ += static_cast<int>(count);
    } else if (token == "MOTION") {
      if (!stack.empty()) return tokens.error("MOTION before the hierarchy was closed");
      break;
    } else {
      return tokens.error(cat("unknown keyword '", token, "' in HIERARCHY"));
    }
  }
  if (!saw_root) return tokens.error("no ROOT joint");

  // Motion header.
  FUSION_RETURN_IF_ERROR(tokens.expect("Frames:"));
  FUSION_ASSIGN_OR_RETURN(const long frames, tokens.integer());
  if (frames < 0) return tokens.error("negative frame count");
  FUSION_RETURN_IF_ERROR(tokens.expect("Frame"));
  FUSION_RETURN_IF_ERROR(tokens.expect("Time:"));
  FUSION_ASSIGN_OR_RETURN(motion.frame_time_s_, tokens.number());
  if (motion.frame_time_s_ <= 0) return tokens.error("frame time must be positive");
  if (frames > 0 && motion.num_channels_ == 0)
    return tokens.error(cat("Frames: ", frames, " but the hierarchy has no channels"));

  // Rows: one line per frame with exactly num_channels values, as many as the file holds. A
  // count that disagrees with Frames: is read with a warning (exporters get it wrong by one);
  // a row with too few or too many values is an error at its line.
  const size_t most_values = tokens.remaining() / 2 + 1;  // a value takes two bytes at least
  motion.values_.reserve(
      std::min<size_t>(static_cast<size_t>(frames) * motion.num_channels_, most_values));
  long rows = 0;
  while (motion.num_channels_ > 0 && !tokens.done()) {
    const int row_line = tokens.line();
    for (int c = 0; c < motion.num_channels_; ++c) {
      if (c > 0 && (tokens.done() || tokens.line() != row_line)) {
        return Status::error(ErrorCode::kParseError,
                             cat(name, ":", row_line, ": frame ", rows, " has ", c,
                                 " values, expected ", motion.num_channels_));
      }
      auto value = tokens.number();
      if (!value.ok()) return value.status();
      motion.values_.push_back(*value);
    }
    if (!tokens.done() && tokens.line() == row_line) {
      return Status::error(ErrorCode::kParseError,
                           cat(name, ":", row_line, ": frame ", rows, " has more than ",
                               motion.num_channels_, " values"));
    }
    if (++rows > std::numeric_limits<int>::max())
      return tokens.error("more frames than this reader can index");
  }
  if (rows == 0 && frames > 0)
    return tokens.error(cat("Frames: ", frames, " but the motion section has no rows"));
  if (rows != frames) {
    motion.warnings_.push_back(cat(name, ": Frames: says ", frames, " but the motion section has ",
                                   rows, " rows; read ", rows));
    log::warning("bvh", motion.warnings_.back());
  }
  motion.num_frames_ = static_cast<int>(rows);
  return motion;
}

bool BvhMotion::is_ancestor(int ancestor, int joint) const {
  for (int j = joints_[joint].parent; j >= 0; j = joints_[j].parent)
    if (j == ancestor) return true;
  return false;
}

int BvhMotion::find(std::string_view name) const {
  for (size_t i = 0; i < joints_.size(); ++i)
    if (joints_[i].name == name) return static_cast<int>(i);
  return -1;
}

Eigen::Matrix3d BvhMotion::local_rotation(int frame, int joint) const {
  const BvhJoint& j = joints_[joint];
  Eigen::Matrix3d r = Eigen::Matrix3d::Identity();
  for (size_t c = 0; c < j.channels.size(); ++c) {
    const double radians = value(frame, j.first_channel + static_cast<int>(c)) * M_PI / 180.0;
    switch (j.channels[c]) {
      case BvhChannel::kXrotation:
        r = r * Eigen::AngleAxisd(radians, Eigen::Vector3d::UnitX());
        break;
      case BvhChannel::kYrotation:
        r = r * Eigen::AngleAxisd(radians, Eigen::Vector3d::UnitY());
        break;
      case BvhChannel::kZrotation:
        r = r * Eigen::AngleAxisd(radians, Eigen::Vector3d::UnitZ());
        break;
      default:
        break;
    }
  }
  return r;
}

Eigen::Vector3d BvhMotion::local_translation(int frame, int joint) const {
  const BvhJoint& j = joints_[joint];
  Eigen::Vector3d t = j.offset;
  for (size_t c = 0; c < j.channels.size(); ++c) {
    const double v = value(frame, j.first_channel + static_cast<int>(c));
    switch (j.channels[c]) {
      case BvhChannel::kXposition:
        t.x() = v;
        break;
      case BvhChannel::kYposition:
        t.y() = v;
        break;
      case BvhChannel::kZposition:
        t.z() = v;
        break;
      default:
        break;
    }
  }
  return t;
}

void BvhMotion::world_transforms(int frame, std::vector<Eigen::Isometry3d>* out) const {
  out->resize(joints_.size());
  for (size_t i = 0; i < joints_.size(); ++i) {
    Eigen::Isometry3d local = Eigen::Isometry3d::Identity();
    local.linear() = local_rotation(frame, static_cast<int>(i));
    local.translation() = local_translation(frame, static_cast<int>(i));
    const int parent = joints_[i].parent;
    (*out)[i] = parent < 0 ? local : (*out)[parent] * local;
  }
}

}  // namespace fusion::data
