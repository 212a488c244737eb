#include "endoscale/core/version.h"

namespace endoscale {

std::string EndoscaleVersion() { return ENDOSCALE_VERSION; }

}  // namespace endoscale
