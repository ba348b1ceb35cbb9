// fusion-derive-body: derives the default body's rest skeleton from the shipped captures and
// writes runtime/body/default_body_data.cc (or prints it).
//
//   fusion-derive-body --bandai build/data/bandai2 --manipnet build/data/manipnet
//                      [--takes 40] [--out runtime/body/default_body_data.cc]
#include <cstdio>
#include <fstream>
#include <iostream>
#include <string>

#include "data/default_body_derivation.h"

namespace {

struct Params {
  fusion::data::DefaultBodyDerivationParams derivation;
  std::string out;  // empty: print to stdout
};

void usage() {
  std::fprintf(stderr,
               "usage: fusion-derive-body --bandai DIR --manipnet DIR [--takes N] [--out FILE]\n"
               "  --bandai DIR    unpacked bandai2-bvh.tar.xz (holds data/*.bvh)\n"
               "  --manipnet DIR  unpacked manipnet-hands.tar.xz (holds <object>/*Hand.bvh)\n"
               "  --takes N       body takes to read, in file-name order (default 40)\n"
               "  --out FILE      write the C++ source there instead of stdout\n");
}

}  // namespace

int main(int argc, char** argv) {
  Params params;
  for (int i = 1; i < argc; ++i) {
    const std::string arg = argv[i];
    const bool has_value = i + 1 < argc;
    if (arg == "--bandai" && has_value) {
      params.derivation.bandai_dir = argv[++i];
    } else if (arg == "--manipnet" && has_value) {
      params.derivation.manipnet_dir = argv[++i];
    } else if (arg == "--takes" && has_value) {
      params.derivation.max_body_takes = std::stoi(argv[++i]);
    } else if (arg == "--out" && has_value) {
      params.out = argv[++i];
    } else {
      usage();
      return 2;
    }
  }
  if (params.derivation.bandai_dir.empty() || params.derivation.manipnet_dir.empty()) {
    usage();
    return 2;
  }
  const auto derived = fusion::data::derive_default_body(params.derivation);
  if (!derived.ok()) {
    std::fprintf(stderr, "fusion-derive-body: %s\n", derived.status().to_string().c_str());
    return 1;
  }
  std::cerr << derived->report;
  const std::string command =
      "fusion-derive-body --bandai <bandai2> --manipnet <manipnet> --takes " +
      std::to_string(params.derivation.max_body_takes);
  const std::string source = fusion::data::default_body_source(*derived, command);
  if (params.out.empty()) {
    std::cout << source;
  } else {
    std::ofstream(params.out) << source;
  }
  return 0;
}
