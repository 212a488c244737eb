#include "endoscale/core/models.h"

#include <cstdlib>
#include <filesystem>
#include <vector>

namespace endoscale {

std::string ShippedModelPath(const std::string& name) {
  std::vector<std::filesystem::path> dirs;
  if (const char* env = std::getenv("ENDOSCALE_MODELS_DIR")) dirs.emplace_back(env);
  dirs.emplace_back(ENDOSCALE_INSTALLED_MODELS_DIR);
  dirs.emplace_back(ENDOSCALE_SOURCE_MODELS_DIR);
  for (const auto& dir : dirs) {
    if (std::filesystem::exists(dir / name)) return (dir / name).string();
  }
  return {};
}

}  // namespace endoscale
