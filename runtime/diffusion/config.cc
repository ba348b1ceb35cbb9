#include "diffusion/config.h"

#include <fstream>
#include <nlohmann/json.hpp>
#include <sstream>

#include "core/strings.h"

namespace fusion::diffusion {

std::string DenoiserConfig::to_json() const {
  nlohmann::json j = {
      {"name", name},   {"feature_dim", feature_dim}, {"frames", frames}, {"layers", layers},
      {"width", width}, {"feedforward", feedforward}, {"heads", heads},   {"dropout", dropout}};
  if (skip_error > 0) j["skip_error"] = skip_error;  // older builds read models without one
  return j.dump();
}

Result<DenoiserConfig> denoiser_config_from_json(const std::string& json_text,
                                                 const std::string& what) {
  nlohmann::json j;
  try {
    j = nlohmann::json::parse(json_text);
  } catch (const nlohmann::json::parse_error& e) {
    return Status::error(ErrorCode::kParseError, cat(what, ": ", e.what()));
  }
  if (!j.is_object()) return Status::error(ErrorCode::kParseError, cat(what, ": not an object"));
  DenoiserConfig c;
  c.name = "custom";
  for (const auto& [key, value] : j.items()) {
    auto positive = [&](int* field) -> Status {
      if (!value.is_number_integer() || value.get<int>() < 1)
        return Status::error(ErrorCode::kInvalidArgument,
                             cat(what, ": '", key, "' must be a positive integer"));
      *field = value.get<int>();
      return ok_status();
    };
    if (key == "name") {
      if (!value.is_string())
        return Status::error(ErrorCode::kInvalidArgument, cat(what, ": 'name' must be a string"));
      c.name = value.get<std::string>();
    } else if (key == "feature_dim") {
      FUSION_RETURN_IF_ERROR(positive(&c.feature_dim));
    } else if (key == "frames") {
      FUSION_RETURN_IF_ERROR(positive(&c.frames));
    } else if (key == "layers") {
      FUSION_RETURN_IF_ERROR(positive(&c.layers));
    } else if (key == "width") {
      FUSION_RETURN_IF_ERROR(positive(&c.width));
    } else if (key == "feedforward") {
      FUSION_RETURN_IF_ERROR(positive(&c.feedforward));
    } else if (key == "heads") {
      FUSION_RETURN_IF_ERROR(positive(&c.heads));
    } else if (key == "dropout") {
      if (!value.is_number() || value.get<double>() < 0 || value.get<double>() >= 1)
        return Status::error(ErrorCode::kInvalidArgument,
                             cat(what, ": 'dropout' must be in [0, 1)"));
      c.dropout = value.get<double>();
    } else if (key == "skip_error") {
      if (!value.is_number() || value.get<double>() < 0 || value.get<double>() > 1)
        return Status::error(ErrorCode::kInvalidArgument,
                             cat(what, ": 'skip_error' must be in [0, 1]"));
      c.skip_error = value.get<double>();
    } else {
      return Status::error(ErrorCode::kInvalidArgument,
                           cat(what, ": unknown key '", key,
                               "' (expected name, feature_dim, frames, layers, width, ",
                               "feedforward, heads, dropout, skip_error)"));
    }
  }
  if (c.width % c.heads != 0) {
    return Status::error(ErrorCode::kInvalidArgument,
                         cat(what, ": width ", c.width, " is not a multiple of heads ", c.heads));
  }
  return c;
}

Result<DenoiserConfig> denoiser_config(const std::string& name_or_file) {
  DenoiserConfig c;
  if (name_or_file == "stream") return c;
  if (name_or_file == "paper") {
    c.name = "paper";
    c.layers = 9;
    c.width = 512;
    c.feedforward = 1024;
    c.heads = 4;
    return c;
  }
  if (name_or_file == "tiny") {
    c.name = "tiny";
    c.layers = 2;
    c.width = 64;
    c.feedforward = 128;
    c.heads = 2;
    return c;
  }
  std::ifstream in(name_or_file);
  if (!in) {
    return Status::error(ErrorCode::kNotFound,
                         cat("config '", name_or_file,
                             "': not a size name (paper, stream, tiny) nor a readable file"));
  }
  std::stringstream text;
  text << in.rdbuf();
  return denoiser_config_from_json(text.str(), name_or_file);
}

}  // namespace fusion::diffusion
